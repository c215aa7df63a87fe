"""The range table (usdfire/ranges.py): interval semantics, agreement with the
schema docs, and the validation pass and solver guards really asking it."""
from __future__ import annotations

import math

import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from usdfire import solver_params as P
from usdfire import tokens as T
from usdfire.model import Settings
from usdfire.plugin.generate import SCHEMA_SOURCE
from usdfire.ranges import NON_NEGATIVE, POSITIVE, RANGES, Range, simulation_scalars
from usdfire.solver_params import spread_params
from usd_helpers import new_stage
from usdfire.stage.problems import errors
from usdfire.stage.read import read
from usdfire.stage.validate import check


def test_interval_semantics_and_words():
    seg = RANGES[T.FLAMES_SEGMENTS]
    assert [seg.contains(v) for v in (0, 1, 64, 65, 32.0)] == [False, True, True, False, True]
    assert str(seg) == "[1, 64]" and seg.rule == "in [1, 64]"
    assert NON_NEGATIVE.contains(0.0) and not NON_NEGATIVE.contains(-1e-300)
    assert not POSITIVE.contains(0.0) and POSITIVE.contains(1e-300)
    assert str(NON_NEGATIVE) == "[0, inf)" and NON_NEGATIVE.rule == ">= 0"
    assert str(POSITIVE) == "(0, inf)" and POSITIVE.rule == "> 0"
    for r in (seg, NON_NEGATIVE, POSITIVE):
        assert not any(r.contains(v) for v in (math.nan, math.inf, -math.inf, None, "x"))
    assert str(Range(2, 5, lo_open=True, hi_open=True)) == "(2, 5)"


def _schema_docs() -> dict[str, str]:
    layer = Sdf.Layer.FindOrOpen(str(SCHEMA_SOURCE))
    return {p.name: " ".join(p.documentation.split()) for prim in layer.rootPrims for p in prim.properties}


#: per-vertex primvars are documented with the attribute they override
_OVERRIDES = {T.PRIMVAR_FUEL_DENSITY: T.FUEL_DENSITY, T.PRIMVAR_OXYGEN: T.FUEL_OXYGEN}


@pytest.mark.parametrize("name", sorted(RANGES))
def test_table_agrees_with_the_schema_doc(name):
    doc = _schema_docs()[_OVERRIDES.get(name, name)]
    r = RANGES[name]
    assert str(r) in doc, f"{name}: schema doc does not state {r}: {doc!r}"
    if math.isfinite(r.cap):
        assert f"at most {r.cap:g}" in doc, f"{name}: schema doc does not state the cap {r.cap:g}"


def _outside(r: Range) -> float:
    return r.lo if r.lo_open else r.lo - 1.0


@pytest.mark.parametrize("name", simulation_scalars() + [T.FLAMES_SEGMENTS])
def test_validation_rejects_a_value_just_outside(fire_stage, name):
    stage = Usd.Stage.Open(str(fire_stage))
    attr = stage.GetPrimAtPath("/World/Fire").GetAttribute(name)
    value = _outside(RANGES[name])
    attr.Set(int(value) if name == T.FLAMES_SEGMENTS else value)
    bad = [p for p in errors(check(stage)) if p.attribute == name]
    assert bad and bad[0].path == "/World/Fire" and RANGES[name].rule.split()[-1] in bad[0].message


def test_inside_values_pass_validation(fire_stage):
    stage = Usd.Stage.Open(str(fire_stage))
    sim = stage.GetPrimAtPath("/World/Fire")
    for name in simulation_scalars():
        r = RANGES[name]
        sim.GetAttribute(name).Set(r.lo + 0.5 if r.lo_open else r.lo)
    assert not [p for p in errors(check(stage)) if p.attribute in RANGES]


def test_speed_guard_uses_the_table():
    s = Settings(path="/World/Fire", start_time_code=1.0, end_time_code=24.0, time_codes_per_second=24.0,
                 spread_speed=0.1, spread_wind_factor=-0.5)
    with pytest.raises(ValueError, match=r"/World/Fire: fire:spread:windFactor = -0.5 must be finite and >= 0"):
        spread_params(s)


# -- each row of the table is enforced exactly once, by ranges.violation ------------------------
#: (inside, just outside) the shipped range, where the generic choice does not fit the scene:
#: the int settings, the frame range, and a voxel size (> 0 would voxelize the open plane)
_SPECIAL = {T.FLUID_RESOLUTION: ((16, 16, 16), (4, 16, 16)), T.FLAMES_SEGMENTS: (8, 65),
            T.SIM_START: (1.0, math.nan), T.IGNITION_TIME: (1.0, math.nan), T.SIM_END: (5.0, math.nan),
            T.FUEL_VOXEL_SIZE: (0.0, -1.0)}


def _values(name: str):
    """(a value inside the shipped range of ``name``, one just outside it; NaN for a row
    that only asks for a number)."""
    if name in _SPECIAL:
        return _SPECIAL[name]
    r = RANGES[name]
    if math.isinf(r.lo):
        return 1.0, math.nan
    return min(r.lo + 1.0, r.hi, r.cap), (r.lo if r.lo_open else r.lo - 1.0)


def _prim_of(name: str) -> str:
    if name.startswith(("fire:fuel:", "primvars:")):
        return "/World/Plane"
    if name.startswith("fire:wind:"):
        return "/World/Wind"
    if name == T.IGNITION_TIME:
        return "/World/Fire/Ignite"
    return "/World/Fire"


def _scene(name: str, value) -> Usd.Stage:
    """fire_stage's shape, built with plain pxr, plus a wind; ``name`` authored as ``value``."""
    stage = new_stage()
    mesh = UsdGeom.Mesh.Define(stage, "/World/Plane")
    n = 5
    pts = [(i / (n - 1), 0.0, j / (n - 1)) for j in range(n) for i in range(n)]
    quads = [(j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i)
             for j in range(n - 1) for i in range(n - 1)]
    mesh.CreatePointsAttr(pts)
    mesh.CreateFaceVertexCountsAttr([4] * len(quads))
    mesh.CreateFaceVertexIndicesAttr([k for q in quads for k in q])
    mesh.GetPrim().AddAppliedSchema(T.FIRE_FUEL_API)
    ig = stage.DefinePrim("/World/Fire/Ignite", T.FIRE_IGNITION)
    ig.CreateRelationship(T.IGNITION_TARGET).SetTargets(["/World/Plane"])
    ig.CreateAttribute(T.IGNITION_POINTS, Sdf.ValueTypeNames.Point3fArray).Set([(0.5, 0.0, 0.5)])
    wind = stage.DefinePrim("/World/Wind", T.FIRE_WIND)
    wind.CreateAttribute(T.WIND_TYPE, Sdf.ValueTypeNames.Token).Set("turbulence")
    sim = stage.DefinePrim("/World/Fire", T.FIRE_SIMULATION)
    sim.CreateAttribute(T.SIM_END, Sdf.ValueTypeNames.Double).Set(5.0)
    sim.CreateAttribute(T.FLAMES_ENABLED, Sdf.ValueTypeNames.Bool).Set(False)
    prim = stage.GetPrimAtPath(_prim_of(name))
    if name.startswith("primvars:"):
        pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(name.removeprefix("primvars:"), Sdf.ValueTypeNames.FloatArray,
                                                     UsdGeom.Tokens.vertex)
        pv.Set([value] * len(pts))
    else:
        spec = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(T.FIRE_FUEL_API) \
            if name.startswith("fire:fuel:") else prim.GetPrimDefinition()
        type_name = spec.GetSchemaAttributeSpec(name).typeName
        prim.CreateAttribute(name, type_name).Set(Gf.Vec3i(*value) if name == T.FLUID_RESOLUTION else value)
    return stage


_SHIPPED = dict(RANGES)


def _reported(stage, name: str) -> list:
    return [p for p in errors(check(stage)) if p.attribute == name]


@pytest.mark.parametrize("name", list(RANGES))
def test_each_row_is_enforced_exactly_once(monkeypatch, name):
    """A legal value passes; the same value with the row patched to exclude it is refused once
    by ``check`` and by the Python API; a value outside the shipped range with the row patched
    to allow anything passes ``check``: no second copy of the bound anywhere."""
    value, outside = _values(name)
    stage = _scene(name, value)
    assert _reported(stage, name) == [], "a legal value is refused"
    inputs = read(stage)
    P.check(inputs)

    lo = value[0] if isinstance(value, tuple) else value
    monkeypatch.setitem(RANGES, name, Range(float(lo), lo_open=True))     # excludes exactly ``value``
    bad = _reported(stage, name)
    assert len(bad) == 1 and bad[0].path == _prim_of(name), bad
    if name not in (T.FUEL_VOXEL_SIZE, T.FUEL_ISOVALUE):    # meshes read no voxel size or isovalue
        with pytest.raises(ValueError) as exc:
            P.check(inputs)
        assert sum(f": {name} = " in line for line in str(exc.value).splitlines()) == 1, exc.value

    if math.isinf(_SHIPPED[name].lo):
        return                 # a row that only asks for a number has no bound to open
    monkeypatch.setitem(RANGES, name, Range(-math.inf, lo_open=True) if name != T.FLUID_RESOLUTION
                        else Range(1))       # the resolution stays a count, a grid of 0 cells is no grid
    stage = _scene(name, outside)
    assert _reported(stage, name) == [], "a second check of the same bound"
