"""Authoring API: put fire on an existing USD asset without raw attribute strings.

Keyword names map to schema attributes by a fixed rule: the first word is the
namespace after ``fire:`` and the rest is camelCase (names outside those namespaces are camelCase
after ``fire:``), e.g. ``spread_speed`` ->
``fire:spread:speed``, ``flames_peak_length`` -> ``fire:flames:peakLength``.
Unknown names raise ``ValueError`` listing the valid ones, so a typo never
authors a stray attribute.

    stage = Usd.Stage.Open("asset.usda")
    apply_fuel(stage.GetPrimAtPath("/World/Sphere"), density=1.0, burn_duration=3)
    add_ignition(stage, "/World/Ignite", target="/World/Sphere", points=[(0, 1, 0)])
    add_wind(stage, "/World/Breeze", type="uniform", direction=(1, 0, 0), speed=0.5)
    add_simulation(stage, "/World/Fire", spread_speed=0.1, seed=7)
"""
from __future__ import annotations

from typing import Iterable, Mapping

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import usdfire  # noqa: F401  (registers the schema before any stage is used)
from usdfire import tokens as T
from usdfire.stage.query import schema_definition


_NAMESPACES = ("fuel", "wind", "spread", "flames", "fluid", "look")


def _camel(words: list[str]) -> str:
    return words[0] + "".join(w[:1].upper() + w[1:] for w in words[1:])


def attr_name(keyword: str) -> str:
    """``flames_peak_length`` -> ``fire:flames:peakLength``; ``start_time`` -> ``fire:startTime``."""
    words = keyword.split("_")
    if words[0] in _NAMESPACES and len(words) > 1:
        return f"fire:{words[0]}:{_camel(words[1:])}"
    return f"fire:{_camel(words)}"


def _set_schema_attrs(prim: Usd.Prim, schema: str, values: Mapping[str, object]) -> None:
    definition = schema_definition(schema)
    valid = set(definition.GetPropertyNames())
    for key, value in values.items():
        if value is None:
            continue
        name = attr_name(key)
        if name not in valid:
            raise ValueError(f"{prim.GetPath()}: {schema} has no property {name!r} "
                             f"(from keyword {key!r}); valid: {sorted(valid)}")
        attr = prim.GetAttribute(name)
        if isinstance(value, Mapping):          # {time code: value} time samples
            for time, v in value.items():
                attr.Set(_to_usd(attr, v), Usd.TimeCode(float(time)))
        else:
            attr.Set(_to_usd(attr, value))


def _to_usd(attr: Usd.Attribute, value):
    type_name = attr.GetTypeName()
    if isinstance(value, np.ndarray) or (isinstance(value, (list, tuple)) and type_name.isArray):
        return type_name.type.pythonClass(np.asarray(value).tolist()) if type_name.isArray else value
    if isinstance(value, (tuple, list, np.ndarray)):
        return type_name.type.pythonClass(*[type(v)(v) for v in np.asarray(value).tolist()])
    return value


def _prim(prim, path, what: str) -> Usd.Prim:
    """The prim ``prim`` (a Usd.Prim, or a Usd.Stage with ``path``), or ValueError naming
    the path and why there is none (a typo, a payload that is not loaded)."""
    from usdfire.stage.reference_checks import missing_prim

    if isinstance(prim, Usd.Stage):
        found = prim.GetPrimAtPath(str(path))
        if not found:
            raise ValueError(f"{what}: {missing_prim(prim, path)}")
        return found
    if prim is None or not prim.IsValid():
        raise ValueError(f"{what}: the prim given is invalid: stage.GetPrimAtPath found nothing at its "
                         "path (a typo, or it is inside a payload that is not loaded); call "
                         f"{what}(stage, path, ...) to have the path checked and named")
    return prim


def _targets_exist(stage: Usd.Stage, paths, what: str) -> None:
    from usdfire.stage.reference_checks import missing_prim

    for p in paths:
        if not stage.GetPrimAtPath(str(p)):
            raise ValueError(f"{what}: {missing_prim(stage, p)}")


def apply_fuel(prim: Usd.Prim | Usd.Stage, path: str | None = None, *, density: float | None = None, oxygen: float | None = None,
               burn_duration: float | None = None, combustible: bool | None = None,
               density_field: str | None = None, isovalue: float | None = None,
               voxel_size: float | None = None,
               vertex_density: Iterable[float] | None = None,
               vertex_oxygen: Iterable[float] | None = None) -> Usd.Prim:
    """Apply ``FireFuelAPI`` to a Mesh or Volume, with optional per-vertex overrides.

    ``vertex_density``/``vertex_oxygen`` (one float per mesh point) author
    ``primvars:fire:fuelDensity``/``primvars:fire:oxygen`` with vertex interpolation.
    ``apply_fuel(stage, "/path", ...)`` finds the prim itself. ValueError naming the
    path for a prim that is not there or not loaded.
    """
    prim = _prim(prim, path, "apply_fuel")
    if prim.IsInstanceProxy():
        from usdfire.stage.instancing import FIX, instance_root_of

        raise ValueError(f"{prim.GetPath()}: cannot apply FireFuelAPI inside the instance "
                         f"{instance_root_of(prim).GetPath()} (instanceable = true; USD ignores "
                         f"opinions below it). Fix: {FIX}")
    if not (prim.IsA(UsdGeom.Mesh) or prim.GetTypeName() == "Volume"):
        raise ValueError(f"{prim.GetPath()}: FireFuelAPI goes on a Mesh or a Volume, "
                         f"not a {prim.GetTypeName() or 'typeless prim'}")
    prim.ApplyAPI(T.FIRE_FUEL_API)
    _set_schema_attrs(prim, T.FIRE_FUEL_API, dict(
        fuel_density=density, fuel_oxygen=oxygen, fuel_burn_duration=burn_duration,
        fuel_combustible=combustible, fuel_density_field=density_field,
        fuel_isovalue=isovalue, fuel_voxel_size=voxel_size))
    for name, values in (("fire:fuelDensity", vertex_density), ("fire:oxygen", vertex_oxygen)):
        if values is None:
            continue
        values = np.asarray(list(values), dtype=np.float32)
        n = len(UsdGeom.Mesh(prim).GetPointsAttr().Get() or [])
        if values.shape != (n,):
            raise ValueError(f"{prim.GetPath()}: primvars:{name} needs {n} values (one per point), "
                             f"got {values.shape}")
        UsdGeom.PrimvarsAPI(prim).CreatePrimvar(
            name, Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex).Set(Vt.FloatArray(values.tolist()))
    return prim


def add_ignition(stage: Usd.Stage, path: str, *, target: str, points=((0.0, 0.0, 0.0),),
                 time: float | None = None, translate=None) -> Usd.Prim:
    """Define a ``FireIgnition`` igniting ``target`` at ``points`` (local space) at time code ``time``;
    ValueError naming ``target`` when it is not on the stage (or not loaded)."""
    _targets_exist(stage, [target], "add_ignition")
    prim = stage.DefinePrim(path, T.FIRE_IGNITION)
    prim.CreateRelationship(T.IGNITION_TARGET).SetTargets([Sdf.Path(target)])
    prim.GetAttribute(T.IGNITION_POINTS).Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in points]))
    if time is not None:
        prim.GetAttribute(T.IGNITION_TIME).Set(float(time))
    if translate is not None:
        UsdGeom.Xformable(prim).AddTranslateOp().Set(Gf.Vec3d(*map(float, translate)))
    return prim


def add_wind(stage: Usd.Stage, path: str, *, type: str = "uniform", direction=None,
             speed: float | Mapping[float, float] | None = None, radius: float | None = None,
             frequency: float | None = None, file: str | None = None,
             field_name: str | None = None, translate=None) -> Usd.Prim:
    """Define a ``FireWind`` basis field. ``speed`` may be {time code: m/s} for b_i(t)."""
    if type not in T.WIND_TYPES:
        raise ValueError(f"{path}: {T.WIND_TYPE} = {type!r} is not one of {T.WIND_TYPES}")
    prim = stage.DefinePrim(path, T.FIRE_WIND)
    _set_schema_attrs(prim, T.FIRE_WIND, dict(
        wind_type=type, wind_direction=direction, wind_speed=speed, wind_radius=radius,
        wind_frequency=frequency, wind_field_name=field_name))
    if file is not None:
        prim.GetAttribute(T.WIND_FILE).Set(Sdf.AssetPath(file))
    if translate is not None:
        UsdGeom.Xformable(prim).AddTranslateOp().Set(Gf.Vec3d(*map(float, translate)))
    return prim


def add_simulation(stage: Usd.Stage, path: str = "/World/Fire", *, fuels=(), ignitions=(),
                   winds=(), **settings) -> Usd.Prim:
    """Define a ``FireSimulation``; ``settings`` are keywords like ``spread_speed=0.1``,
    ``start_time=1``, ``seed=3``, ``fluid_resolution=(32, 48, 32)``. ValueError naming a
    fuel, ignition or wind path that is not on the stage (or not loaded)."""
    _targets_exist(stage, [*fuels, *ignitions, *winds], "add_simulation")
    prim = stage.DefinePrim(path, T.FIRE_SIMULATION)
    for rel_name, targets in ((T.SIM_FUELS, fuels), (T.SIM_IGNITIONS, ignitions), (T.SIM_WINDS, winds)):
        if targets:
            prim.CreateRelationship(rel_name).SetTargets([Sdf.Path(str(t)) for t in targets])
    _set_schema_attrs(prim, T.FIRE_SIMULATION, settings)
    return prim


#: stage metadata :func:`new_fire_layer` copies from the asset's root layer
COPIED_METADATA = ("upAxis", "metersPerUnit", "timeCodesPerSecond", "framesPerSecond",
                   "startTimeCode", "endTimeCode", "defaultPrim")


def new_fire_layer(path, over, *, reference: bool = False) -> Usd.Stage:
    """Create the fire layer ``path`` over the asset ``over``, and return its stage.

    The new layer sublayers ``over`` (relative to ``path`` when both are on
    disk) and copies the asset root layer's ``upAxis``, ``metersPerUnit``,
    ``timeCodesPerSecond``, ``framesPerSecond``, start/end time codes and
    ``defaultPrim``: USD reads those from the root layer only, so a layer
    without them would simulate the asset in USD's fallback units (see
    :mod:`usdfire.stage.units`). Values the asset does not author are left
    unauthored. The stage's edit target is the new layer; author fire on it
    with :func:`apply_fuel` and friends, then ``stage.GetRootLayer().Save()``.

    ``reference=True`` brings the asset in as a reference on its default prim
    instead of a sublayer (the asset must have a ``defaultPrim``).
    Raises ValueError when ``over`` cannot be opened or ``path`` already exists.
    """
    import os
    from pathlib import Path

    path, over_path = Path(path), Path(over)
    asset = Sdf.Layer.FindOrOpen(str(over_path))
    if asset is None:
        raise ValueError(f"new_fire_layer: cannot open the asset layer {over}")
    if path.exists():
        raise ValueError(f"new_fire_layer: {path} already exists (choose a new path)")
    path.parent.mkdir(parents=True, exist_ok=True)
    target, here = over_path.resolve(), path.resolve().parent
    if os.path.commonpath([target, here]) == os.sep:   # nothing shared but "/": keep it absolute
        asset_path = str(target)
    else:
        rel = os.path.relpath(target, here)
        asset_path = rel if rel.startswith(".") else f"./{rel}"
    layer = Sdf.Layer.CreateNew(str(path))
    if layer is None:
        raise ValueError(f"new_fire_layer: cannot create {path}")
    src = asset.pseudoRoot
    for key in COPIED_METADATA:
        if src.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, src.GetInfo(key))
    if reference:
        if not asset.defaultPrim:
            raise ValueError(f"new_fire_layer: {over} has no defaultPrim to reference")
        prim = Sdf.CreatePrimInLayer(layer, f"/{asset.defaultPrim}")
        prim.specifier = Sdf.SpecifierDef
        prim.referenceList.Prepend(Sdf.Reference(asset_path))
    else:
        layer.subLayerPaths.append(asset_path)
    layer.Save()
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(layer)
    return stage
