"""Checks a stage before it is simulated: one pass serving ``check``, ``info`` and ``simulate``.

Every problem names the prim path and the attribute, so a TD can fix it in
their DCC. ``usdfire check`` prints them all and exits 1 when any is an error;
:func:`usdfire.stage.read.read` (behind ``info`` and ``simulate``) runs the same
:func:`check` and refuses a stage with errors, so whatever would stop ``info``
or ``simulate`` is reported by ``check`` first:

* types: every ``fire:*`` property and fuel primvar read by the schema's type
  (:mod:`usdfire.stage.typed`); time samples refused where the solvers read a
  setting once, every sample of an animated one checked;
* values: finite and in range (each attribute's range is in its message; the
  run-bounding limits live in :mod:`usdfire.limits`);
* stage metadata: ``upAxis`` Y or Z, ``metersPerUnit`` > 0,
  ``timeCodesPerSecond`` and the frame range finite and bounded;
* geometry: points, faces, primvars (indices applied), world transforms finite
  and invertible, fuels neither vanishing nor astronomically far;
* files: fuel and wind VDBs opened through the guarded reader
  (:mod:`usdfire.stage.files`), sublayers checked;
* participants: inactive prims are not fuels; fuels inside instances refused.
"""
from __future__ import annotations

import math
import re

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdValidation, UsdVol

import usdfire  # noqa: F401
from usdfire import limits, ranges
from usdfire import tokens as T
from usdfire.stage import typed
from usdfire.stage.problems import Problem, StageError, errors
from usdfire.stage.grid_checks import fuel_grid_problems
from usdfire.stage.reference_checks import (missing_target, seed_problems, subset_fuel_problem,
                                           unloaded_problem)

__all__ = ["Problem", "StageError", "check", "errors", "participants", "simulation_prims",
           "usd_validation_problems"]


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


#: where the output goes when no FireSimulation is authored (usdfire.sim.simulate_to_layer)
DEFAULT_SIM_PATH = "/World/Fire"


def simulation_prims(stage: Usd.Stage) -> list[Usd.Prim]:
    return [p for p in stage.Traverse() if p.GetTypeName() == T.FIRE_SIMULATION]


class _Reader:
    """Typed values of one prim, skipping properties whose type is already reported wrong."""

    def __init__(self, prim: Usd.Prim, out: list[Problem]):
        self.prim = prim
        self.path = str(prim.GetPath())
        found = typed.property_problems(prim)
        out += found
        self.bad = {p.attribute for p in found if p.severity == "error"}
        self.out = out

    def get(self, name: str):
        if name in self.bad:
            return None
        try:
            return typed.get(self.prim, name)
        except (TypeError, ValueError) as exc:   # a value that does not convert to its own type
            self.out.append(Problem(self.path, name, f"value cannot be read as its type: {exc}"))
            self.bad.add(name)
            return None

    def values(self, name: str) -> list[tuple[float | None, object]]:
        """(time or None, converted value) for the default and every time sample."""
        if name in self.bad:
            return []
        attr = self.prim.GetAttribute(name)
        want = typed.family(typed.expected_types(self.prim).get(name, ""))
        out = []
        for t, v in typed.samples(attr):
            try:
                out.append((t, typed.convert(want, v)))
            except (TypeError, ValueError) as exc:
                self.out.append(Problem(self.path, name, f"value {v!r} cannot be read: {exc}"))
                self.bad.add(name)
                return []
        return out

    def scalar(self, name: str, lo: float | None = None, hi: float | None = None, *,
               lo_open: bool = False, hi_open: bool = False, why: str = "",
               rule: str | None = None) -> None:
        """Every authored value of ``name`` finite and within [lo, hi] (open ends when asked);
        ``rule``: the range as the message states it (e.g. :attr:`usdfire.ranges.Range.rule`)."""
        for t, v in self.values(name):
            at = "" if t is None else f" at time {t:g}"
            ok = math.isfinite(v) and (lo is None or (v > lo if lo_open else v >= lo)) \
                and (hi is None or (v < hi if hi_open else v <= hi))
            if not ok:
                rng = [rule] if rule else []
                if lo is not None and not rule:
                    rng.append(f"{'>' if lo_open else '>='} {lo:g}")
                if hi is not None and not rule:
                    rng.append(f"{'<' if hi_open else '<='} {hi:g}")
                self.out.append(Problem(self.path, name, f"value {v!r}{at} must be finite"
                                        + (f" and {' and '.join(rng)}" if rng else "") + why))
                return


# -- stage metadata ----------------------------------------------------------------
def _frame_range(stage: Usd.Stage, sim: Usd.Prim | None) -> tuple[float, float]:
    start = end = None
    if sim is not None:
        r = _Reader(sim, [])
        start, end = r.get(T.SIM_START), r.get(T.SIM_END)
        if sim.GetAttribute(T.SIM_START) and not sim.GetAttribute(T.SIM_START).HasAuthoredValue():
            start = None
        if sim.GetAttribute(T.SIM_END) and not sim.GetAttribute(T.SIM_END).HasAuthoredValue():
            end = None
    start = float(stage.GetStartTimeCode()) if start is None else start
    end = float(stage.GetEndTimeCode()) if end is None else end
    return start, end


def _check_metadata(stage: Usd.Stage) -> list[Problem]:
    out = []
    if stage.HasAuthoredMetadata("upAxis"):
        up = stage.GetMetadata("upAxis")
        if up not in ("Y", "Z"):
            out.append(Problem("/", "upAxis", f"value {up!r} is not 'Y' or 'Z' (USD allows only "
                                              "these two, upper case)"))
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    if not (math.isfinite(mpu) and mpu > 0):
        out.append(Problem("/", "metersPerUnit", f"value {mpu!r} must be finite and > 0"))
    fps = float(stage.GetTimeCodesPerSecond())
    lo, hi = limits.TIME_CODES_PER_SECOND
    if not (math.isfinite(fps) and lo <= fps <= hi):
        out.append(Problem("/", "timeCodesPerSecond", f"value {fps!r} must be finite and in "
                                                      f"[{lo:g}, {hi:g}] frames per second"))
    for key, value in (("startTimeCode", stage.GetStartTimeCode()), ("endTimeCode", stage.GetEndTimeCode())):
        if stage.HasAuthoredMetadata(key) and not math.isfinite(float(value)):
            out.append(Problem("/", key, f"value {value!r} must be finite"))
    return out


def _check_layers(stage: Usd.Stage) -> list[Problem]:
    """Sublayers that do not open (missing, empty, another format, corrupt) name their file."""
    from usdfire.stage.files import layer_file_problem

    out = []
    seen = set()

    def walk(layer):
        if layer is None or layer.identifier in seen:
            return
        seen.add(layer.identifier)
        for sub in layer.subLayerPaths:
            resolved = layer.ComputeAbsolutePath(sub)
            no_format = _missing_format_note(f"@{resolved}@")     # e.g. an .abc this build cannot read
            bad = (Problem(layer.realPath or layer.identifier, "subLayers",
                           f"layer {resolved} cannot be read{no_format}") if no_format
                   else layer_file_problem(resolved, layer.realPath or layer.identifier))
            if bad is None:
                try:
                    child = Sdf.Layer.FindOrOpen(resolved)
                except Exception as exc:  # Tf.ErrorException from the file format
                    bad = Problem(layer.realPath or layer.identifier, "subLayers",
                                  f"layer {resolved} cannot be read: {safe_message(exc)}")
                else:
                    if child is None:
                        bad = Problem(layer.realPath or layer.identifier, "subLayers",
                                      f"layer {resolved} cannot be opened")
                    else:
                        walk(child)
            if bad is not None:
                out.append(bad)

    walk(stage.GetRootLayer())
    return out


# -- geometry ----------------------------------------------------------------------
def world_matrix(prim: Usd.Prim) -> np.ndarray | None:
    """4x4 local-to-world (column vectors) at the default time; None if USD cannot compute it."""
    try:
        m = UsdGeom.XformCache(Usd.TimeCode.Default()).GetLocalToWorldTransform(prim)
    except Exception:  # Tf.ErrorException from a malformed xformOp
        return None
    return np.array(m, dtype=np.float64).T


def _check_transform(prim: Usd.Prim, mpu: float, *, invertible: bool) -> tuple[list[Problem], np.ndarray | None]:
    path = str(prim.GetPath())
    m = world_matrix(prim)
    ops = UsdGeom.Xformable(prim).GetOrderedXformOps() if prim.IsA(UsdGeom.Xformable) else []
    where = "xformOpOrder"
    for op in ops:
        v = op.Get()
        if v is not None and not np.all(np.isfinite(np.asarray(v, dtype=np.float64))):
            return [Problem(path, op.GetOpName(), f"value {v} is not finite (NaN/inf)")], None
    if m is None or not np.all(np.isfinite(m)):
        return [Problem(path, where, "the world transform is not finite (an ancestor's xformOp holds "
                                     "NaN/inf)")], None
    if float(np.abs(m[:3, 3]).max()) * mpu > limits.MAX_COORDINATE_M:
        name = next((op.GetOpName() for op in ops if op.GetOpType() == UsdGeom.XformOp.TypeTranslate), where)
        return [Problem(path, name, f"the prim sits {float(np.abs(m[:3, 3]).max()) * mpu:.3g} m from the "
                                    f"origin (over {limits.MAX_COORDINATE_M:g} m): check its transform "
                                    "and the stage's metersPerUnit")], None
    if invertible:
        sv = np.linalg.svd(m[:3, :3], compute_uv=False)
        if sv.min() <= 1e-12 * max(sv.max(), 1e-300) or sv.min() * mpu < 1e-12:
            name = next((op.GetOpName() for op in ops if op.GetOpType() == UsdGeom.XformOp.TypeScale), where)
            return [Problem(path, name, f"the world transform collapses the prim (scale factors "
                                        f"{np.round(sv, 15).tolist()}); every scale must be non-zero")], None
    return [], m


def _check_mesh(prim: Usd.Prim, reader: _Reader, mpu: float) -> list[Problem]:
    path = str(prim.GetPath())
    mesh = UsdGeom.Mesh(prim)
    try:
        pts = mesh.GetPointsAttr().Get()
        counts = mesh.GetFaceVertexCountsAttr().Get()
        idx = mesh.GetFaceVertexIndicesAttr().Get()
    except Exception as exc:
        return [Problem(path, "points", f"mesh cannot be read: {exc}")]
    if pts is None or len(pts) == 0:
        return [Problem(path, "points", "mesh has no points")]
    out = []
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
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
    xf, m = _check_transform(prim, mpu, invertible=True)
    out += xf
    if not out:
        from usdfire.fields.triangulate import triangulate
        tris = triangulate(counts, idx)
        world = pts @ m[:3, :3].T + m[:3, 3]
        a, b, c = world[tris[:, 0]], world[tris[:, 1]], world[tris[:, 2]]
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        extent = float(np.ptp(world, axis=0).max())
        scale = max(extent, 1e-300)
        if np.all(area <= 1e-12 * scale * scale):
            out.append(Problem(path, "points", "degenerate mesh: every face has zero area"))
        elif extent * mpu < limits.MIN_FUEL_EXTENT_M:
            out.append(Problem(path, "points", f"the mesh is {extent * mpu:.3g} m across in world space "
                                               f"(under {limits.MIN_FUEL_EXTENT_M:g} m): check its scale "
                                               "and the stage's metersPerUnit"))
        elif float(np.abs(world).max()) * mpu > limits.MAX_COORDINATE_M:
            out.append(Problem(path, "points", f"the mesh lies {float(np.abs(world).max()) * mpu:.3g} m "
                                               f"from the origin (over {limits.MAX_COORDINATE_M:g} m): "
                                               "check its transform and units"))
        else:
            voxel = reader.get(T.FUEL_VOXEL_SIZE)
            if voxel:
                out += _check_voxel_size(path, extent, float(voxel))
                import trimesh
                if not out and not trimesh.Trimesh(world, tris, process=False).is_watertight:
                    out.append(Problem(path, T.FUEL_VOXEL_SIZE,
                                       f"value {voxel:g} asks to burn this mesh as a volume, but the mesh "
                                       "is not watertight (its inside is undefined); use 0 to burn its "
                                       "surface"))
    n = len(pts)
    for pv in typed.FUEL_PRIMVARS:
        attr = prim.GetAttribute(pv)
        if pv in reader.bad or f"{pv}:indices" in reader.bad or not attr or not attr.HasAuthoredValue():
            continue
        try:
            vals, interp = typed.flattened_primvar(prim, pv)
        except Exception as exc:
            out.append(Problem(path, pv, f"cannot be read: {exc}"))
            continue
        if vals is None:
            ind = prim.GetAttribute(f"{pv}:indices")
            why = f" (its {pv}:indices point past its values)" if ind and ind.HasAuthoredValue() else ""
            out.append(Problem(path, pv, f"has no usable values{why}"))
            continue
        if interp in ("vertex", "varying") and len(vals) != n:
            out.append(Problem(path, pv, f"{len(vals)} values for {n} points ({interp} interpolation)"))
            continue
        if interp == "constant" and len(vals) != 1:
            out.append(Problem(path, pv, f"{len(vals)} values with constant interpolation (needs exactly 1)"))
            continue
        if interp not in ("vertex", "varying", "constant"):
            out.append(Problem(path, pv, f"interpolation {interp!r} not supported (use vertex or constant)"))
            continue
        if not np.all(np.isfinite(vals)):
            out.append(Problem(path, pv, "non-finite value (NaN/inf)"))
        elif np.any(vals < 0):
            out.append(Problem(path, pv, f"negative value {float(vals.min())} (must be >= 0)"))
        elif np.any(vals > limits.MAX_FUEL_FACTOR):
            out.append(Problem(path, pv, f"value {float(vals.max())} over {limits.MAX_FUEL_FACTOR:g}"))
    return out


def _check_voxel_size(path: str, extent: float, voxel: float) -> list[Problem]:
    across = extent / voxel
    if across < limits.MIN_VOXELS_ACROSS:
        return [Problem(path, T.FUEL_VOXEL_SIZE,
                        f"value {voxel:g} gives {across:.3g} voxels across a mesh {extent:.3g} units wide "
                        f"(needs >= {limits.MIN_VOXELS_ACROSS})")]
    n = (across + 3) ** 3
    if n > limits.MAX_GRID_VOXELS:
        return [Problem(path, T.FUEL_VOXEL_SIZE,
                        f"value {voxel:g} gives a grid of about {n:.3g} voxels for a mesh {extent:.3g} units "
                        f"wide (at most {limits.MAX_GRID_VOXELS:.3g}; {n * 4 / 2**30:.3g} GiB per float field)")]
    return []


def _check_volume(prim: Usd.Prim, reader: _Reader, mpu: float) -> list[Problem]:
    from usdfire.stage import files

    path = str(prim.GetPath())
    out, _m = _check_transform(prim, mpu, invertible=True)
    field_name = reader.get(T.FUEL_DENSITY_FIELD) or "density"
    targets = relationship_targets(prim, f"field:{field_name}")
    if not targets:
        return out + [Problem(path, f"field:{field_name}",
                              f"volume fuel has no field named {field_name!r} ({T.FUEL_DENSITY_FIELD})")]
    field = prim.GetStage().GetPrimAtPath(targets[0])
    if not field or not field.IsActive():
        return out + [Problem(path, f"field:{field_name}", missing_target(prim.GetStage(), targets[0]))]
    if not field.IsA(UsdVol.OpenVDBAsset):
        return out + [Problem(path, f"field:{field_name}", f"target {targets[0]} is a "
                                                           f"{field.GetTypeName() or 'typeless prim'}, "
                                                           "not an OpenVDBAsset")]
    fpath = str(field.GetPath())
    asset_attr = UsdVol.OpenVDBAsset(field).GetFilePathAttr()
    try:
        asset = asset_attr.Get()
        grid_name = UsdVol.OpenVDBAsset(field).GetFieldNameAttr().Get() or field_name
    except Exception as exc:
        return out + [Problem(fpath, "filePath", f"cannot be read: {exc}")]
    if asset_attr.GetNumTimeSamples():
        return out + [Problem(fpath, "filePath", "is time-sampled; a fuel's density is read once (author "
                                                 "one default file)")]
    if asset is None or not asset.resolvedPath:
        return out + [Problem(fpath, "filePath", f"the VDB {asset.path if asset else None!r} of field "
                                                 f"{field_name!r} of {path} does not resolve to a file")]
    found = files.vdb_problems(asset.resolvedPath, fpath, "filePath", str(grid_name), False, "fieldName")
    if found or _m is None or out:
        return out + found
    g = files.vdb_grid_info(asset.resolvedPath, fpath, "filePath")[str(grid_name)]
    lo = np.asarray(g.origin) + np.asarray(g.index_lo) * np.asarray(g.voxel_size)
    hi = lo + (np.asarray(g.shape) - 1) * np.asarray(g.voxel_size)
    with np.errstate(all="ignore"):
        world = np.stack([lo, hi]) @ _m[:3, :3].T + _m[:3, 3]
        h = float(g.voxel_size[0]) * float(np.linalg.svd(_m[:3, :3], compute_uv=False).min())
    far = float(np.abs(world).max()) * mpu if np.all(np.isfinite(world)) else math.inf
    if far > limits.MAX_COORDINATE_M:
        return [Problem(fpath, "filePath", f"the grid {grid_name!r} lies {far:.3g} m from the origin in "
                                           f"world space (over {limits.MAX_COORDINATE_M:g} m)")]
    if not (math.isfinite(h) and h * mpu >= limits.MIN_FUEL_EXTENT_M / 100):
        return [Problem(fpath, "filePath", f"the grid {grid_name!r} has voxels {h * mpu:.3g} m wide in "
                                           f"world space: check the prim's scale and the VDB's transform")]
    return fuel_grid_problems(asset.resolvedPath, fpath, str(grid_name))


def _check_fuel(prim: Usd.Prim, mpu: float) -> list[Problem]:
    path = str(prim.GetPath())
    out: list[Problem] = []
    if prim.IsInstanceProxy() or prim.IsInstance():
        return [Problem(path, "instanceable",
                        "the fuel is inside an instance (or is one): usdfire writes its results on an "
                        "over of the fuel, which USD does not allow in instances; set instanceable = false "
                        "on its instance root for the fire setup")]
    r = _Reader(prim, out)
    r.scalar(T.FUEL_DENSITY, 0.0, limits.MAX_FUEL_FACTOR)
    r.scalar(T.FUEL_OXYGEN, 0.0, limits.MAX_FUEL_FACTOR)
    r.scalar(T.FUEL_BURN_DURATION, 0.0, lo_open=True)
    r.scalar(T.FUEL_ISOVALUE, 0.0, lo_open=True)
    r.scalar(T.FUEL_VOXEL_SIZE, 0.0)
    r.bad |= {p.attribute for p in out if p.severity == "error"}
    if prim.IsA(UsdGeom.Mesh):
        out += _check_mesh(prim, r, mpu)
    elif prim.GetTypeName() == "Volume":
        out += _check_volume(prim, r, mpu)
        out += [Problem(path, pv, "per-vertex fuel primvars apply to meshes; ignored on a Volume", "warning")
                for pv in typed.FUEL_PRIMVARS if prim.GetAttribute(pv).HasAuthoredValue()]
    else:
        out.append(Problem(path, "apiSchemas", f"FireFuelAPI on a {prim.GetTypeName() or 'typeless'} prim; "
                                               "it must be a Mesh or a Volume"))
    return out


def _instance_note(prim: Usd.Prim) -> str:
    """" (it is inside the instance <root>: ...)" for an instance proxy, else ""."""
    from usdfire.stage.instancing import FIX, instance_root_of

    root = instance_root_of(prim)
    return f" (it is inside the instance {root.GetPath()}, instanceable = true. Fix: {FIX})" if root else ""


def _check_ignition(stage: Usd.Stage, prim: Usd.Prim, mpu: float) -> list[Problem]:
    path = str(prim.GetPath())
    out: list[Problem] = []
    r = _Reader(prim, out)
    targets = relationship_targets(prim, T.IGNITION_TARGET) if T.IGNITION_TARGET not in r.bad else []
    if T.IGNITION_TARGET in r.bad:
        pass
    elif len(targets) != 1:
        out.append(Problem(path, T.IGNITION_TARGET, f"needs exactly one target, has {len(targets)}"))
    else:
        target = stage.GetPrimAtPath(targets[0])
        if not target:
            out.append(Problem(path, T.IGNITION_TARGET, missing_target(stage, targets[0])))
        elif not target.IsActive():
            out.append(Problem(path, T.IGNITION_TARGET, f"target {targets[0]} is inactive (active = false)"))
        elif not target.HasAPI(T.FIRE_FUEL_API):
            out.append(Problem(path, T.IGNITION_TARGET,
                               f"target {targets[0]} has no FireFuelAPI{_instance_note(target)}"))
        elif typed.get(target, T.FUEL_COMBUSTIBLE) is False:
            out.append(Problem(path, T.IGNITION_TARGET, f"target {targets[0]} is not combustible "
                                                        f"({T.FUEL_COMBUSTIBLE} = false)", "warning"))
    pts = r.get(T.IGNITION_POINTS)
    if T.IGNITION_POINTS in r.bad:
        pass
    elif pts is None or len(pts) == 0:
        out.append(Problem(path, T.IGNITION_POINTS, "no ignition points"))
    elif not np.all(np.isfinite(pts)):
        out.append(Problem(path, T.IGNITION_POINTS, "non-finite point (NaN/inf)"))
    r.scalar(T.IGNITION_TIME)
    xf, m = _check_transform(prim, mpu, invertible=False)
    if m is not None and pts is not None and len(pts) and T.IGNITION_POINTS not in r.bad \
            and np.all(np.isfinite(pts)):
        with np.errstate(all="ignore"):
            world = pts @ m[:3, :3].T + m[:3, 3]
        far = float(np.abs(world).max()) * mpu if np.all(np.isfinite(world)) else math.inf
        if far > limits.MAX_COORDINATE_M:
            out.append(Problem(path, T.IGNITION_POINTS, f"a seed lies {far:.3g} m from the origin (over "
                                                        f"{limits.MAX_COORDINATE_M:g} m)"))
    return out + xf


def _check_wind(prim: Usd.Prim, mpu: float) -> list[Problem]:
    from usdfire.stage import files

    path = str(prim.GetPath())
    out: list[Problem] = []
    r = _Reader(prim, out)
    kind = r.get(T.WIND_TYPE)
    if T.WIND_TYPE not in r.bad and kind not in T.WIND_TYPES:
        out.append(Problem(path, T.WIND_TYPE, f"value {kind!r} is not one of {list(T.WIND_TYPES)}"))
    d = r.get(T.WIND_DIRECTION)
    if T.WIND_DIRECTION not in r.bad and (d is None or not np.all(np.isfinite(d))
                                          or np.linalg.norm(d) == 0):
        out.append(Problem(path, T.WIND_DIRECTION, f"value {None if d is None else d.tolist()} must be a "
                                                   "finite non-zero vector"))
    r.scalar(T.WIND_SPEED)
    r.scalar(T.WIND_RADIUS, 0.0)
    r.scalar(T.WIND_FREQUENCY, 0.0, lo_open=True)
    xf, m = _check_transform(prim, mpu, invertible=True)
    out += xf
    if m is not None and d is not None and T.WIND_DIRECTION not in r.bad and np.all(np.isfinite(d)) \
            and np.linalg.norm(d) != 0:     # a zero vector is reported as such above
        if np.linalg.norm(d @ m[:3, :3].T) == 0:
            out.append(Problem(path, T.WIND_DIRECTION, "is zero in world space"))
    if kind == "field" and T.WIND_FILE not in r.bad:
        asset = r.get(T.WIND_FILE)
        resolved = asset.resolvedPath if asset else ""
        if not resolved:
            out.append(Problem(path, T.WIND_FILE, f"type 'field' needs an existing VDB file, got "
                                                  f"{asset.path if asset else None!r}"))
        elif T.WIND_FIELD_NAME not in r.bad:
            out += files.vdb_problems(resolved, path, T.WIND_FILE, str(r.get(T.WIND_FIELD_NAME)), True,
                                      T.WIND_FIELD_NAME)
    return out


def _check_simulation(stage: Usd.Stage, sim: Usd.Prim) -> list[Problem]:
    path = str(sim.GetPath())
    out: list[Problem] = []
    r = _Reader(sim, out)
    r.scalar(T.SIM_START)
    r.scalar(T.SIM_END)
    for name in ranges.simulation_scalars():      # the allowed ranges live in usdfire.ranges
        rng = ranges.RANGES[name]
        r.scalar(name, rng.lo, None if math.isinf(rng.hi) else rng.hi, lo_open=rng.lo_open,
                 hi_open=rng.hi_open, why=" (m/s)" if name == T.SPREAD_SPEED else "", rule=rng.rule)
    r.scalar(T.LOOK_EXPOSURE)
    seg, seg_range = r.get(T.FLAMES_SEGMENTS), ranges.RANGES[T.FLAMES_SEGMENTS]
    if seg is not None and not seg_range.contains(seg):
        out.append(Problem(path, T.FLAMES_SEGMENTS, f"value {seg} not in {seg_range}"))
    res, res_range = r.get(T.FLUID_RESOLUTION), ranges.RANGES[T.FLUID_RESOLUTION]
    if res is not None and not all(res_range.contains(int(v)) for v in res):
        out.append(Problem(path, T.FLUID_RESOLUTION, f"value {tuple(int(v) for v in res)}: each must be "
                                                     f"in {res_range}"))
    bnd = r.get(T.FLUID_BOUNDARY)
    if bnd is not None and bnd not in T.FLUID_BOUNDARIES:
        out.append(Problem(path, T.FLUID_BOUNDARY, f"value {bnd!r} is not one of {list(T.FLUID_BOUNDARIES)}"))
    lo, hi = r.get(T.FLUID_DOMAIN_MIN), r.get(T.FLUID_DOMAIN_MAX)
    if {T.FLUID_DOMAIN_MIN, T.FLUID_DOMAIN_MAX} & r.bad:
        pass
    elif (lo is None) != (hi is None):
        out.append(Problem(path, T.FLUID_DOMAIN_MAX if hi is None else T.FLUID_DOMAIN_MIN,
                           "fire:fluid:domainMin and domainMax must be authored together"))
    elif lo is not None and not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        out.append(Problem(path, T.FLUID_DOMAIN_MAX, "fire:fluid:domainMin/domainMax must be finite"))
    elif lo is not None and not np.all(hi > lo):
        out.append(Problem(path, T.FLUID_DOMAIN_MAX, f"domainMax {tuple(hi)} must exceed domainMin {tuple(lo)}"))
    out += _check_look(sim, r)
    for rel_name in (T.SIM_FUELS, T.SIM_IGNITIONS, T.SIM_WINDS):
        if rel_name in r.bad:
            continue
        for target in relationship_targets(sim, rel_name):
            p = stage.GetPrimAtPath(target)
            if not p:
                out.append(Problem(path, rel_name, missing_target(stage, target)))
            elif not p.IsActive():
                out.append(Problem(path, rel_name, f"target {target} is inactive (active = false): "
                                                   "not simulated", "warning"))
    return out


def _check_look(sim: Usd.Prim, r: _Reader) -> list[Problem]:
    path = str(sim.GetPath())
    out = []
    colors = r.get(T.LOOK_LAYER_COLORS)
    thr = r.get(T.LOOK_LAYER_THRESHOLDS)
    if colors is not None and not np.all(np.isfinite(colors)):
        out.append(Problem(path, T.LOOK_LAYER_COLORS, "non-finite colour (NaN/inf)"))
    elif colors is not None and np.any(colors < 0):
        out.append(Problem(path, T.LOOK_LAYER_COLORS, f"negative colour component {float(colors.min())}"))
    if thr is not None and not np.all(np.isfinite(thr)):
        out.append(Problem(path, T.LOOK_LAYER_THRESHOLDS, "non-finite threshold (NaN/inf)"))
    elif colors is not None and thr is not None:
        if len(colors) != len(thr) or len(thr) == 0:
            out.append(Problem(path, T.LOOK_LAYER_THRESHOLDS,
                               f"{len(thr)} thresholds for {len(colors)} layer colours (need the same, >= 1)"))
        elif np.any(thr <= 0) or np.any(np.diff(thr) >= 0):
            out.append(Problem(path, T.LOOK_LAYER_THRESHOLDS,
                               f"value {thr.tolist()} must be > 0 and strictly decreasing (innermost first)"))
    if not out and not r.bad & {T.LOOK_LAYER_COLORS, T.LOOK_LAYER_THRESHOLDS, T.LOOK_ISOVALUE,
                                T.LOOK_INTENSITY, T.LOOK_EXPOSURE}:
        from usdfire.stage.look import read_look
        try:
            read_look(sim, validate=True)
        except ValueError as exc:
            msg = str(exc).removeprefix(f"{path}: ")
            attr = next((a for a in (T.LOOK_LAYER_COLORS, T.LOOK_LAYER_THRESHOLDS, T.LOOK_ISOVALUE,
                                     T.LOOK_INTENSITY) if a in msg), "")
            out.append(Problem(path, attr, msg))
    return out


def _check_run_bounds(stage: Usd.Stage, sim: Usd.Prim | None, surface: bool) -> list[Problem]:
    """Frame count and flame sub-steps bounded (:mod:`usdfire.limits`)."""
    where = str(sim.GetPath()) if sim is not None else "/"
    fps = float(stage.GetTimeCodesPerSecond())
    start, end = _frame_range(stage, sim)
    out = []
    if not (math.isfinite(start) and math.isfinite(end)):
        return out   # reported with the attribute / metadata that holds it
    if end < start:
        return [Problem(where, T.SIM_END if sim is not None else "endTimeCode",
                        f"end time {end:g} is before start time {start:g}")]
    frames = math.floor(end - start + 1e-9) + 1
    if frames > limits.MAX_FRAMES:
        out.append(Problem(where, T.SIM_END if sim is not None else "endTimeCode",
                           f"the range {start:g}..{end:g} is {frames} frames (at most {limits.MAX_FRAMES})"))
    lo_fps, hi_fps = limits.TIME_CODES_PER_SECOND
    if sim is None or not surface or not (math.isfinite(fps) and lo_fps <= fps <= hi_fps):
        return out
    r = _Reader(sim, [])
    if not r.get(T.FLAMES_ENABLED) or T.FLAMES_LIFETIME in r.bad:
        return out
    life = r.get(T.FLAMES_LIFETIME)
    if life is None or not (math.isfinite(life) and life > 0):
        return out
    lo = 8.0 / (fps * limits.MAX_FLAME_SUBSTEPS_PER_FRAME)
    hi = limits.MAX_FLAME_PREROLL_FRAMES / (1.2 * fps)
    if not lo <= life <= hi:
        out.append(Problem(where, T.FLAMES_LIFETIME,
                           f"value {life:g} s at {fps:g} frames/s must be in [{lo:.3g}, {hi:.3g}] s: flames "
                           f"sub-step at lifetime/8 (at most {limits.MAX_FLAME_SUBSTEPS_PER_FRAME} sub-steps "
                           f"a frame) and pre-roll 1.2 lifetimes (at most "
                           f"{limits.MAX_FLAME_PREROLL_FRAMES} frames)"))
    return out


def relationship_targets(prim: Usd.Prim, name: str) -> list:
    """Targets of relationship ``name`` ([] when it is absent or authored as something else)."""
    rel = prim.GetRelationship(name)
    if not rel:
        return []
    try:
        return list(rel.GetTargets())
    except Exception:  # Tf.ErrorException: "is not a relationship" (reported by the type check)
        return []


def safe_message(exc: BaseException) -> str:
    """``str(exc)`` for USD's exceptions, whose text may hold bytes that are not UTF-8."""
    try:
        text = str(exc)
    except UnicodeDecodeError:
        return (f"{type(exc).__name__} (its message holds bytes that are not UTF-8: the file has "
                "corrupt or non-text bytes)")
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return " / ".join(dict.fromkeys(lines)) or type(exc).__name__


def _is_surface_fuel(prim: Usd.Prim) -> bool:
    """A mesh fuel burnt as a surface (no positive fire:fuel:voxelSize)."""
    if not (prim.IsA(UsdGeom.Mesh) and prim.HasAPI(T.FIRE_FUEL_API)):
        return False
    try:
        voxel = typed.get(prim, T.FUEL_VOXEL_SIZE)
    except (TypeError, ValueError):
        return True
    return not (voxel and voxel > 0)


def participants(stage: Usd.Stage, sim: Usd.Prim | None):
    """(fuel prims, ignition prims, wind prims) of a simulation: its relationships, or all.

    Inactive prims (``active = false``) never take part, even when a relationship
    lists them (``check`` warns about those).
    """
    def chosen(rel_name, predicate):
        targets = relationship_targets(sim, rel_name) if sim else []
        if targets:
            return [p for p in (stage.GetPrimAtPath(t) for t in targets) if p and p.IsActive()]
        return [p for p in stage.Traverse() if predicate(p)]
    fuels = chosen(T.SIM_FUELS, lambda p: p.HasAPI(T.FIRE_FUEL_API))
    ignitions = chosen(T.SIM_IGNITIONS, lambda p: p.GetTypeName() == T.FIRE_IGNITION)
    winds = chosen(T.SIM_WINDS, lambda p: p.GetTypeName() == T.FIRE_WIND)
    return fuels, ignitions, winds


def check(stage: Usd.Stage, sim_path: str | None = None, strict: bool = False) -> list[Problem]:
    """Every problem that would stop (errors) or surprise (warnings) a simulation.

    One pass serves ``check``, ``info`` and ``simulate``. UsdValidation findings
    are scoped (:func:`usd_validation_problems`): errors on the prims taking part
    in the fire, warnings elsewhere unless ``strict``. Units and axes
    (:mod:`usdfire.stage.units`) and fire opinions hidden by instancing
    (:mod:`usdfire.stage.instancing`) are checked too.
    """
    from usdfire.stage.instancing import instancing_problems
    from usdfire.stage.units import units_problems

    out = _check_layers(stage)
    if errors(out):   # a layer that does not open: USD's validators would only repeat it, or raise
        return out
    out += [Problem(*f) for f in units_problems(stage) + instancing_problems(stage)]
    out += _check_metadata(stage)
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    mpu = mpu if math.isfinite(mpu) and mpu > 0 else 1.0
    sims = simulation_prims(stage)
    sim = None
    if sim_path:
        sim = stage.GetPrimAtPath(sim_path)
        if not sim or sim.GetTypeName() != T.FIRE_SIMULATION:
            return (_scoped_validation(stage, None, strict) + out
                    + [Problem(sim_path, "", "no FireSimulation prim at this path")])
    elif len(sims) > 1:
        out.append(Problem(str(sims[0].GetPath()), "",
                           f"{len(sims)} FireSimulation prims; choose one with --sim", "warning"))
    if sim is None and sims:
        sim = sims[0]
    where = sim if sim is not None else stage.GetPrimAtPath(DEFAULT_SIM_PATH)
    if where and not where.IsActive():
        return out + [Problem(str(where.GetPath()), "active",
                              "the FireSimulation is inactive (active = false), and the output is written "
                              "under it: activate it, or remove it to simulate with the schema defaults")]
    if sim is not None:
        out += _check_simulation(stage, sim)
    fuels, ignitions, winds = participants(stage, sim)
    for p in fuels:
        if p.IsInstanceProxy() and any(q.path == str(p.GetPath()) for q in out):
            continue    # the instancing answer is said (usdfire.stage.instancing), and only it
        if unloaded_problem(p) is not None:
            out.append(unloaded_problem(p))
        elif subset_fuel_problem(p) is not None:
            out.append(subset_fuel_problem(p))
        elif not p.HasAPI(T.FIRE_FUEL_API):
            out.append(Problem(str(p.GetPath()), "apiSchemas",
                               f"listed in fire:fuels but has no FireFuelAPI{_instance_note(p)}"))
        else:
            out += _check_fuel(p, mpu)
    burnable = [p for p in fuels if p.HasAPI(T.FIRE_FUEL_API) and not p.IsInstanceProxy()]
    listed = relationship_targets(sim, T.SIM_FUELS) if sim else []
    if not fuels and not (listed and not any(stage.GetPrimAtPath(t) for t in listed)):  # else: each named
        out.append(Problem(str(sim.GetPath()) if sim else "/", T.SIM_FUELS,
                           "no active prim with FireFuelAPI on the stage"))
    elif burnable and all(typed.get(p, T.FUEL_COMBUSTIBLE) is False for p in burnable):
        out.append(Problem(str(fuels[0].GetPath()), T.FUEL_COMBUSTIBLE,
                           "every fuel is non-combustible: nothing can burn"))
    for p in ignitions:
        found = _check_ignition(stage, p, mpu)
        out += found or seed_problems(stage, p, mpu, world_matrix(p))
    if fuels and not ignitions:
        out.append(Problem(str(sim.GetPath()) if sim else "/", T.SIM_IGNITIONS,
                           "no FireIgnition: nothing will ignite", "warning"))
    for p in winds:
        out += _check_wind(p, mpu)
    out += _check_run_bounds(stage, sim, any(_is_surface_fuel(p) for p in fuels))
    return _scoped_validation(stage, sim, strict) + out


def _scoped_validation(stage: Usd.Stage, sim: Usd.Prim | None, strict: bool) -> list[Problem]:
    """:func:`usd_validation_problems` scoped to the fire setup; a validator that
    raises (a composition error) is one problem, and missing stage metadata, which
    has safe defaults and its own checks here, is a warning."""
    try:
        found = usd_validation_problems(stage, fire_scope(stage, sim), strict)
    except Exception as exc:  # Tf.ErrorException from a composition error
        found = [Problem("/", "", f"USD validation failed: {safe_message(exc)}")]
    return [Problem(p.path, p.attribute, p.message, "warning")
            if ("Metadata" in p.message or "defaultPrim" in p.message) else p
            for p in found]
