"""Checks a stage before it is simulated: schema-level and physical sense.

Every problem names the prim path and the attribute, so a TD can fix it in
their DCC. ``usdfire check`` prints them all and exits 1 when any is an error;
``usdfire.stage.read`` refuses to build solver inputs from a stage with errors.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdValidation

import usdfire  # noqa: F401
from usdfire import ranges, tokens as T


@dataclass(frozen=True)
class Problem:
    path: str          #: prim path
    attribute: str     #: attribute/relationship name, or "" for the prim itself
    message: str
    severity: str = "error"   #: "error" or "warning"

    def __str__(self) -> str:
        where = f"{self.path}.{self.attribute}" if self.attribute else self.path
        return f"{self.severity}: {where}: {self.message}"


class StageError(ValueError):
    """A stage cannot be simulated; ``problems`` lists why."""

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


#: UsdValidation families whose findings never change what is simulated (shading,
#: lights, skinning, physics, media): on a fuel they are warnings like elsewhere
NON_FIRE_VALIDATORS = ("usdShadeValidators:", "usdLuxValidators:", "usdSkelValidators:",
                       "usdPhysicsValidators:", "usdMediaValidators:")
#: findings outside the fire setup listed one by one before the summary line
LISTED_FINDINGS = 5


def _missing_format_note(message: str) -> str:
    """" (...)" naming the file formats this USD build lacks, for a composition error
    about such a file (``.mtlx``, ``.abc``, ...); "" otherwise."""
    from pxr import Sdf

    exts = sorted({m.lower() for m in re.findall(r"@[^@:]*?\.([A-Za-z0-9]+)(?::SDF_FORMAT_ARGS[^@]*)?@",
                                                   message)})
    missing = [e for e in exts if Sdf.FileFormat.FindByExtension(e) is None]
    if not missing:
        return ""
    names = ", ".join(f".{e}" for e in missing)
    return (f" (this USD build has no file format plug-in for {names} files, e.g. usd-core from "
            "PyPI ships without MaterialX and Alembic: what comes from them is skipped)")


def _validation_findings(stage: Usd.Stage) -> list[tuple[str, str, str]]:
    """(prim path or "/", validator name, message) of every Error-type UsdValidation finding."""
    registry = UsdValidation.ValidationRegistry()
    ctx = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    out = []
    for err in ctx.Validate(stage):
        if err.GetType() != UsdValidation.ValidationErrorType.Error:
            continue
        sites = err.GetSites()
        path = str(sites[0].GetPrim().GetPath()) if sites and sites[0].GetPrim() else "/"
        validator = err.GetValidator()
        vname = validator.GetMetadata().name if validator else ""
        message = f"[{err.GetName()}] {err.GetMessage()}"
        if err.GetName() == "CompositionError" or "Composition" in vname:
            message += _missing_format_note(err.GetMessage())
        out.append((path, vname, message))
    return out


def _in_scope(path: str, validator: str, scope) -> bool:
    if validator.startswith(NON_FIRE_VALIDATORS):
        return False
    return any(path == s or path.startswith(s.rstrip("/") + "/") for s in scope)


def usd_validation_problems(stage: Usd.Stage, scope=None, strict: bool = False) -> list[Problem]:
    """Findings of every validator registered with ``pxr.UsdValidation``.

    Without ``scope`` every Error-type finding is an error (the output layer is
    held to that). With ``scope`` (the prim paths that take part in the fire,
    :func:`fire_scope`), a finding on one of those prims or below is an error,
    except from the validator families of :data:`NON_FIRE_VALIDATORS`; every other
    finding is a warning: the first :data:`LISTED_FINDINGS` are listed, then one
    line with their count. ``strict`` makes all of them errors, each listed.
    Composition errors about file formats this USD build lacks say so.
    """
    findings = _validation_findings(stage)
    if scope is None:
        return [Problem(path, "", message) for path, _v, message in findings]
    out, outside = [], []
    for path, validator, message in findings:
        if _in_scope(path, validator, scope):
            out.append(Problem(path, "", message))
        elif strict:
            out.append(Problem(path, "", message + " (outside the fire setup; an error with --strict)"))
        else:
            outside.append(Problem(path, "", message, "warning"))
    if outside:
        out += outside[:LISTED_FINDINGS]
        shown = min(len(outside), LISTED_FINDINGS)
        out.append(Problem("/", "", f"{len(outside)} UsdValidation finding(s) outside the fire setup "
                                    f"({shown} listed); they do not block a run (--strict makes "
                                    "them errors)", "warning"))
    return out


def fire_scope(stage: Usd.Stage, sim: Usd.Prim | None) -> set[str]:
    """Prim paths taking part in the fire: the simulation prim, its fuels, ignitions
    (and their targets) and winds."""
    fuels, ignitions, winds = participants(stage, sim)
    scope = {str(p.GetPath()) for p in fuels + ignitions + winds}
    if sim is not None:
        scope.add(str(sim.GetPath()))
    for ig in ignitions:
        rel = ig.GetRelationship(T.IGNITION_TARGET)
        scope.update(str(t) for t in (rel.GetTargets() if rel else []))
    return scope


def _value(prim: Usd.Prim, name: str):
    attr = prim.GetAttribute(name)
    return attr.Get() if attr else None


def _finite_array(values) -> bool:
    return values is None or bool(np.all(np.isfinite(np.asarray(values, dtype=np.float64))))


def simulation_prims(stage: Usd.Stage) -> list[Usd.Prim]:
    return [p for p in stage.Traverse() if p.GetTypeName() == T.FIRE_SIMULATION]


def _check_mesh(prim: Usd.Prim) -> list[Problem]:
    path = str(prim.GetPath())
    mesh = UsdGeom.Mesh(prim)
    pts = mesh.GetPointsAttr().Get()
    counts = mesh.GetFaceVertexCountsAttr().Get()
    idx = mesh.GetFaceVertexIndicesAttr().Get()
    if pts is None or len(pts) == 0:
        return [Problem(path, "points", "mesh has no points")]
    out = []
    pts = np.asarray(pts, dtype=np.float64)
    if not np.all(np.isfinite(pts)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
        out.append(Problem(path, "points", f"non-finite point (NaN/inf) at index {bad}: {pts[bad].tolist()}"))
    if counts is None or idx is None or len(counts) == 0:
        return out + [Problem(path, "faceVertexCounts", "mesh has no faces")]
    counts = np.asarray(counts)
    idx = np.asarray(idx)
    if np.any(counts < 3):
        out.append(Problem(path, "faceVertexCounts", f"face with {int(counts.min())} vertices (need >= 3)"))
    if counts.sum() != len(idx):
        out.append(Problem(path, "faceVertexIndices",
                           f"{len(idx)} indices but faceVertexCounts sums to {int(counts.sum())}"))
        return out
    if idx.min() < 0 or idx.max() >= len(pts):
        out.append(Problem(path, "faceVertexIndices",
                           f"index out of range [0, {len(pts)}): {int(idx.min())}..{int(idx.max())}"))
        return out
    if not out:
        from usdfire.fields.triangulate import triangulate
        tris = triangulate(counts, idx)
        a, b, c = pts[tris[:, 0]], pts[tris[:, 1]], pts[tris[:, 2]]
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        scale = max(float(np.ptp(pts, axis=0).max()), 1e-30)
        if np.all(area <= 1e-12 * scale * scale):
            out.append(Problem(path, "points", "degenerate mesh: every face has zero area"))
    n = len(pts)
    for pv in (T.PRIMVAR_FUEL_DENSITY, T.PRIMVAR_OXYGEN):
        attr = prim.GetAttribute(pv)
        if not attr or not attr.HasAuthoredValue():
            continue
        vals = np.asarray(attr.Get(), dtype=np.float64)
        interp = UsdGeom.Primvar(attr).GetInterpolation()
        if interp in ("vertex", "varying") and len(vals) != n:
            out.append(Problem(path, pv, f"{len(vals)} values for {n} points ({interp} interpolation)"))
        elif interp not in ("vertex", "varying", "constant"):
            out.append(Problem(path, pv, f"interpolation {interp!r} not supported (use vertex or constant)"))
        if not np.all(np.isfinite(vals)):
            out.append(Problem(path, pv, "non-finite value (NaN/inf)"))
        elif np.any(vals < 0):
            out.append(Problem(path, pv, f"negative value {float(vals.min())} (must be >= 0)"))
    return out


def _check_fuel(prim: Usd.Prim) -> list[Problem]:
    path = str(prim.GetPath())
    out = []
    for name, lo, strict in ((T.FUEL_DENSITY, 0.0, False), (T.FUEL_OXYGEN, 0.0, False),
                             (T.FUEL_BURN_DURATION, 0.0, True), (T.FUEL_ISOVALUE, 0.0, True),
                             (T.FUEL_VOXEL_SIZE, 0.0, False)):
        v = _value(prim, name)
        if v is None:
            continue
        if not math.isfinite(v) or v < lo or (strict and v == lo):
            rel = ">" if strict else ">="
            out.append(Problem(path, name, f"value {v} is not finite and {rel} {lo}"))
    if prim.IsA(UsdGeom.Mesh):
        out += _check_mesh(prim)
    elif prim.GetTypeName() == "Volume":
        field_name = _value(prim, T.FUEL_DENSITY_FIELD) or "density"
        rel = prim.GetRelationship(f"field:{field_name}")
        if not rel or not rel.GetTargets():
            out.append(Problem(path, f"field:{field_name}",
                               f"volume fuel has no field named {field_name!r} ({T.FUEL_DENSITY_FIELD})"))
    else:
        out.append(Problem(path, "apiSchemas", f"FireFuelAPI on a {prim.GetTypeName() or 'typeless'} prim; "
                                               "it must be a Mesh or a Volume"))
    return out


def _instance_note(prim: Usd.Prim) -> str:
    """" (it is inside the instance <root>: ...)" for an instance proxy, else ""."""
    from usdfire.stage.instancing import FIX, instance_root_of

    root = instance_root_of(prim)
    return f" (it is inside the instance {root.GetPath()}, instanceable = true. Fix: {FIX})" if root else ""


def _check_ignition(stage: Usd.Stage, prim: Usd.Prim) -> list[Problem]:
    path = str(prim.GetPath())
    rel = prim.GetRelationship(T.IGNITION_TARGET)
    targets = rel.GetTargets() if rel else []
    out = []
    if len(targets) != 1:
        out.append(Problem(path, T.IGNITION_TARGET, f"needs exactly one target, has {len(targets)}"))
    else:
        target = stage.GetPrimAtPath(targets[0])
        if not target:
            out.append(Problem(path, T.IGNITION_TARGET, f"target {targets[0]} does not exist"))
        elif not target.HasAPI(T.FIRE_FUEL_API):
            out.append(Problem(path, T.IGNITION_TARGET,
                               f"target {targets[0]} has no FireFuelAPI{_instance_note(target)}"))
        elif _value(target, T.FUEL_COMBUSTIBLE) is False:
            out.append(Problem(path, T.IGNITION_TARGET, f"target {targets[0]} is not combustible "
                                                        f"({T.FUEL_COMBUSTIBLE} = false)", "warning"))
    pts = _value(prim, T.IGNITION_POINTS)
    if pts is None or len(pts) == 0:
        out.append(Problem(path, T.IGNITION_POINTS, "no ignition points"))
    elif not _finite_array(pts):
        out.append(Problem(path, T.IGNITION_POINTS, "non-finite point (NaN/inf)"))
    t = _value(prim, T.IGNITION_TIME)
    if t is not None and not math.isfinite(t):
        out.append(Problem(path, T.IGNITION_TIME, f"value {t} is not finite"))
    return out


def _check_wind(prim: Usd.Prim) -> list[Problem]:
    path = str(prim.GetPath())
    out = []
    kind = _value(prim, T.WIND_TYPE)
    if kind not in T.WIND_TYPES:
        out.append(Problem(path, T.WIND_TYPE, f"value {kind!r} is not one of {list(T.WIND_TYPES)}"))
    d = _value(prim, T.WIND_DIRECTION)
    if d is None or not _finite_array(d) or np.linalg.norm(np.asarray(d)) == 0:
        out.append(Problem(path, T.WIND_DIRECTION, f"value {d} must be a finite non-zero vector"))
    attr = prim.GetAttribute(T.WIND_SPEED)
    samples = [attr.Get(t) for t in attr.GetTimeSamples()] or [attr.Get()]
    if not _finite_array(samples):
        out.append(Problem(path, T.WIND_SPEED, "non-finite speed"))
    for name, strict in ((T.WIND_RADIUS, False), (T.WIND_FREQUENCY, True)):
        v = _value(prim, name)
        if v is not None and (not math.isfinite(v) or v < 0 or (strict and v == 0)):
            out.append(Problem(path, name, f"value {v} must be finite and {'>' if strict else '>='} 0"))
    if kind == "field":
        asset = _value(prim, T.WIND_FILE)
        resolved = asset.resolvedPath if asset else ""
        if not resolved:
            out.append(Problem(path, T.WIND_FILE, f"type 'field' needs an existing VDB file, got {asset}"))
    return out


def _check_simulation(stage: Usd.Stage, sim: Usd.Prim) -> list[Problem]:
    path = str(sim.GetPath())
    out = []
    start = _value(sim, T.SIM_START)
    end = _value(sim, T.SIM_END)
    start = stage.GetStartTimeCode() if start is None else start
    end = stage.GetEndTimeCode() if end is None else end
    if end < start:
        out.append(Problem(path, T.SIM_END, f"end time {end} is before start time {start}"))
    for name in ranges.simulation_scalars():
        v = _value(sim, name)
        if v is not None and not ranges.RANGES[name].contains(v):
            out.append(Problem(path, name, f"value {v} must be finite and {ranges.RANGES[name].rule}"))
    seg, seg_range = _value(sim, T.FLAMES_SEGMENTS), ranges.RANGES[T.FLAMES_SEGMENTS]
    if seg is not None and not seg_range.contains(seg):
        out.append(Problem(path, T.FLAMES_SEGMENTS, f"value {seg} not in {seg_range}"))
    res, res_range = _value(sim, T.FLUID_RESOLUTION), ranges.RANGES[T.FLUID_RESOLUTION]
    if res is not None and not all(res_range.contains(int(r)) for r in res):
        out.append(Problem(path, T.FLUID_RESOLUTION, f"value {tuple(res)}: each must be in {res_range}"))
    bnd = _value(sim, T.FLUID_BOUNDARY)
    if bnd is not None and bnd not in T.FLUID_BOUNDARIES:
        out.append(Problem(path, T.FLUID_BOUNDARY, f"value {bnd!r} is not one of {list(T.FLUID_BOUNDARIES)}"))
    lo, hi = _value(sim, T.FLUID_DOMAIN_MIN), _value(sim, T.FLUID_DOMAIN_MAX)
    if (lo is None) != (hi is None):
        out.append(Problem(path, T.FLUID_DOMAIN_MAX if hi is None else T.FLUID_DOMAIN_MIN,
                           "fire:fluid:domainMin and domainMax must be authored together"))
    elif lo is not None and not np.all(np.asarray(hi) > np.asarray(lo)):
        out.append(Problem(path, T.FLUID_DOMAIN_MAX, f"domainMax {tuple(hi)} must exceed domainMin {tuple(lo)}"))
    colors = _value(sim, T.LOOK_LAYER_COLORS)
    thr = _value(sim, T.LOOK_LAYER_THRESHOLDS)
    if colors is not None and thr is not None:
        thr = np.asarray(thr, dtype=np.float64)
        if len(colors) != len(thr) or len(thr) == 0:
            out.append(Problem(path, T.LOOK_LAYER_THRESHOLDS,
                               f"{len(thr)} thresholds for {len(colors)} layer colours (need the same, >= 1)"))
        elif np.any(thr <= 0) or np.any(np.diff(thr) >= 0):
            out.append(Problem(path, T.LOOK_LAYER_THRESHOLDS,
                               f"value {thr.tolist()} must be > 0 and strictly decreasing (innermost first)"))
    for rel_name in (T.SIM_FUELS, T.SIM_IGNITIONS, T.SIM_WINDS):
        rel = sim.GetRelationship(rel_name)
        for target in (rel.GetTargets() if rel else []):
            if not stage.GetPrimAtPath(target):
                out.append(Problem(path, rel_name, f"target {target} does not exist"))
    return out


def participants(stage: Usd.Stage, sim: Usd.Prim | None):
    """(fuel prims, ignition prims, wind prims) of a simulation: its relationships, or all."""
    def chosen(rel_name, predicate):
        rel = sim.GetRelationship(rel_name) if sim else None
        targets = rel.GetTargets() if rel else []
        if targets:
            return [p for p in (stage.GetPrimAtPath(t) for t in targets) if p]
        return [p for p in stage.Traverse() if predicate(p)]
    fuels = chosen(T.SIM_FUELS, lambda p: p.HasAPI(T.FIRE_FUEL_API))
    ignitions = chosen(T.SIM_IGNITIONS, lambda p: p.GetTypeName() == T.FIRE_IGNITION)
    winds = chosen(T.SIM_WINDS, lambda p: p.GetTypeName() == T.FIRE_WIND)
    return fuels, ignitions, winds


def check(stage: Usd.Stage, sim_path: str | None = None, strict: bool = False) -> list[Problem]:
    """Every problem that would stop (errors) or surprise (warnings) a simulation.

    UsdValidation findings are scoped (:func:`usd_validation_problems`): errors on
    the prims taking part in the fire, warnings elsewhere unless ``strict``.
    Units and axes (:mod:`usdfire.stage.units`) and fire opinions hidden by
    instancing (:mod:`usdfire.stage.instancing`) are checked too.
    """
    from usdfire.stage.instancing import instancing_problems
    from usdfire.stage.units import units_problems

    out = [Problem(*f) for f in units_problems(stage) + instancing_problems(stage)]
    sims = simulation_prims(stage)
    sim = None
    if sim_path:
        sim = stage.GetPrimAtPath(sim_path)
        if not sim or sim.GetTypeName() != T.FIRE_SIMULATION:
            return (usd_validation_problems(stage, set(), strict) + out
                    + [Problem(sim_path, "", "no FireSimulation prim at this path")])
    elif len(sims) > 1:
        out.append(Problem(str(sims[0].GetPath()), "",
                           f"{len(sims)} FireSimulation prims; choose one with --sim", "warning"))
    if sim is None and sims:
        sim = sims[0]
    if sim is not None:
        out += _check_simulation(stage, sim)
    fuels, ignitions, winds = participants(stage, sim)
    for p in fuels:
        if not p.HasAPI(T.FIRE_FUEL_API):
            out.append(Problem(str(p.GetPath()), "apiSchemas",
                               f"listed in fire:fuels but has no FireFuelAPI{_instance_note(p)}"))
        else:
            out += _check_fuel(p)
    if not fuels:
        out.append(Problem(str(sim.GetPath()) if sim else "/", T.SIM_FUELS, "no prim with FireFuelAPI on the stage"))
    elif all(_value(p, T.FUEL_COMBUSTIBLE) is False for p in fuels):
        out.append(Problem(str(fuels[0].GetPath()), T.FUEL_COMBUSTIBLE,
                           "every fuel is non-combustible: nothing can burn"))
    for p in ignitions:
        out += _check_ignition(stage, p)
    if fuels and not ignitions:
        out.append(Problem(str(sim.GetPath()) if sim else "/", T.SIM_IGNITIONS,
                           "no FireIgnition: nothing will ignite", "warning"))
    for p in winds:
        out += _check_wind(p)
    return usd_validation_problems(stage, fire_scope(stage, sim), strict) + out


def errors(problems: list[Problem]) -> list[Problem]:
    return [p for p in problems if p.severity == "error"]
