"""The usdFire schema: registration, every property's fallback and round trip, docs, regeneration."""
from __future__ import annotations

from pathlib import Path

import pytest
from pxr import Sdf, Usd, UsdGeom

import usdfire
from usdfire.plugin.generate import SCHEMA_SOURCE, generate, stale_files

SOURCE = Sdf.Layer.FindOrOpen(str(SCHEMA_SOURCE))
CLASSES = ["FireFuelAPI", "FireIgnition", "FireWind", "FireSimulation"]
CONTRACT = {  # docs/schema.md: names that must exist (more may)
    "FireFuelAPI": ["fire:fuel:density", "fire:fuel:oxygen", "fire:fuel:burnDuration",
                    "fire:fuel:combustible", "fire:fuel:densityField", "fire:fuel:isovalue"],
    "FireIgnition": ["fire:target", "fire:points", "fire:time"],
    "FireWind": ["fire:wind:type", "fire:wind:direction", "fire:wind:speed", "fire:wind:radius",
                 "fire:wind:frequency", "fire:wind:file", "fire:wind:fieldName"],
    "FireSimulation": ["fire:fuels", "fire:ignitions", "fire:winds", "fire:startTime", "fire:endTime",
                       "fire:seed", "fire:spread:speed", "fire:spread:windFactor",
                       "fire:spread:slopeFactor", "fire:flames:enabled", "fire:flames:density",
                       "fire:flames:segments", "fire:flames:lifetime", "fire:flames:peakLength",
                       "fire:flames:detachRate", "fire:fluid:enabled", "fire:fluid:resolution",
                       "fire:fluid:boundary", "fire:fluid:viscosity", "fire:fluid:buoyancy",
                       "fire:fluid:cooling", "fire:look:isovalue", "fire:look:layerColors",
                       "fire:look:layerThresholds", "fire:look:intensity"],
}


def source_props(cls):
    spec = SOURCE.GetPrimAtPath(f"/{cls}")
    return {p.name: p for p in spec.properties}


def definition(cls):
    reg = Usd.SchemaRegistry()
    return reg.FindAppliedAPIPrimDefinition(cls) or reg.FindConcretePrimDefinition(cls)


def test_library_is_codeless_usdfire():
    info = SOURCE.GetPrimAtPath("/GLOBAL").customData
    assert info["libraryName"] == "usdFire" and info["skipCodeGeneration"] is True


@pytest.mark.parametrize("cls", CLASSES)
def test_contract_names_registered(cls):
    names = set(definition(cls).GetPropertyNames())
    assert set(CONTRACT[cls]) <= names, set(CONTRACT[cls]) - names
    assert set(source_props(cls)) <= names   # plus inherited (Xformable) properties


@pytest.mark.parametrize("cls", CLASSES)
def test_every_property_documented_with_units_or_range(cls):
    for name, spec in source_props(cls).items():
        doc = spec.documentation
        assert len(doc) > 20, f"{cls}.{name} has no doc"
        if isinstance(spec, Sdf.AttributeSpec) and spec.typeName in (
                Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Double, Sdf.ValueTypeNames.Int):
            assert any(k in doc for k in ("range", "m/s", "seconds", "Kelvin", "time code",
                                          "Time code", "stage units", "Seconds", "per ")), \
                f"{cls}.{name}: doc gives neither units nor range: {doc!r}"


def test_enums_have_allowed_tokens():
    wind = source_props("FireWind")["fire:wind:type"]
    assert list(wind.allowedTokens) == ["uniform", "vortex", "radial", "turbulence", "field"]
    bnd = source_props("FireSimulation")["fire:fluid:boundary"]
    assert list(bnd.allowedTokens) == ["fixed", "periodic"]


def _sample_value(type_name, fallback):
    """A value different from the fallback, of the right type."""
    t = type_name
    if t == Sdf.ValueTypeNames.Bool:
        return not fallback
    if t in (Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Double):
        return (fallback or 0.0) + 0.25
    if t == Sdf.ValueTypeNames.Int:
        return (fallback or 0) + 3
    if t == Sdf.ValueTypeNames.Token:
        return "periodic" if fallback == "fixed" else ("vortex" if fallback == "uniform" else "heat")
    if t == Sdf.ValueTypeNames.Int3:
        from pxr import Gf
        return Gf.Vec3i(9, 10, 11)
    if t in (Sdf.ValueTypeNames.Vector3f, Sdf.ValueTypeNames.Point3f):
        return (0.0, 0.0, 1.0)
    if t == Sdf.ValueTypeNames.Asset:
        return Sdf.AssetPath("wind.vdb")
    if t == Sdf.ValueTypeNames.FloatArray:
        return [3.0, 1.0]
    if t == Sdf.ValueTypeNames.Point3fArray:
        return [(1.0, 2.0, 3.0)]
    if t == Sdf.ValueTypeNames.Color3fArray:
        return [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]
    raise AssertionError(f"no sample for {t}")


@pytest.mark.parametrize("cls", CLASSES)
def test_round_trip_every_property(cls, tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "s.usda"))
    if cls == "FireFuelAPI":
        prim = UsdGeom.Mesh.Define(stage, "/M").GetPrim()
        for name in source_props(cls):       # absent before apply
            assert not prim.GetAttribute(name) and not prim.GetRelationship(name)
        assert prim.ApplyAPI(cls)
    else:
        prim = stage.DefinePrim("/P", cls)
    for name, spec in source_props(cls).items():
        if isinstance(spec, Sdf.RelationshipSpec):
            rel = prim.GetRelationship(name)
            assert rel and not rel.GetTargets()
            rel.SetTargets([Sdf.Path("/M")])
            continue
        attr = prim.GetAttribute(name)
        assert attr, f"{cls}.{name} not defined after apply/define"
        fallback = attr.Get()
        if spec.HasDefaultValue():
            expected = spec.default
            if hasattr(expected, "__len__") and not isinstance(expected, str):
                assert list(fallback) == pytest.approx(list(expected)) if spec.typeName != Sdf.ValueTypeNames.Color3fArray \
                    else [tuple(c) for c in fallback] == [tuple(c) for c in expected]
            else:
                assert fallback == pytest.approx(expected) if isinstance(expected, float) else fallback == expected
        else:
            assert fallback is None   # e.g. fire:time: "unauthored = stage start"
        value = _sample_value(spec.typeName, fallback)
        assert attr.Set(value)
    stage.GetRootLayer().Save()
    reopened = Usd.Stage.Open(str(tmp_path / "s.usda"))
    p2 = reopened.GetPrimAtPath(prim.GetPath())
    for name, spec in source_props(cls).items():
        if isinstance(spec, Sdf.RelationshipSpec):
            assert p2.GetRelationship(name).GetTargets() == [Sdf.Path("/M")]
        else:
            assert p2.GetAttribute(name).HasAuthoredValue()
            assert p2.GetAttribute(name).Get() != spec.default or not spec.HasDefaultValue()


def test_committed_plugin_matches_fresh_generation():
    assert stale_files(generate()) == [], "run `make schema`"


def test_plugin_path_points_at_committed_plugin():
    assert (Path(usdfire.PLUGIN_PATH) / "plugInfo.json").is_file()
    text = (Path(usdfire.PLUGIN_PATH) / "plugInfo.json").read_text()
    assert "@PLUG_INFO" not in text and '"Name": "usdFire"' in text
