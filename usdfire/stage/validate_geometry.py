"""Geometry in the validation pass: world transforms finite, invertible and near the
origin; mesh points, faces and fuel primvars (indices applied); voxel sizes that
give a bounded grid; volume fuels' VDB fields, their files and their extent.
"""
from __future__ import annotations

import math

import numpy as np
from pxr import Usd, UsdGeom, UsdVol

from usdfire import limits, ranges
from usdfire import tokens as T
from usdfire.stage import typed
from usdfire.stage.grid_checks import fuel_grid_problems
from usdfire.stage.problems import Problem
from usdfire.stage.query import relationship_targets
from usdfire.stage.reference_checks import missing_target
from usdfire.stage.query import world_matrix as _world_matrix
from usdfire.stage.validate_reader import PropertyReader


def world_matrix(prim: Usd.Prim) -> np.ndarray | None:
    """4x4 local-to-world (column vectors) at the default time; None if USD cannot compute it."""
    try:
        return _world_matrix(prim)
    except Exception:  # Tf.ErrorException from a malformed xformOp
        return None


def check_transform(prim: Usd.Prim, mpu: float, *, invertible: bool) -> tuple[list[Problem], np.ndarray | None]:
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


def check_mesh(prim: Usd.Prim, reader: PropertyReader, mpu: float) -> list[Problem]:
    path = str(prim.GetPath())
    mesh = UsdGeom.Mesh(prim)
    try:
        # time-sampled meshes (animated caches) are checked at their first sample
        first = Usd.TimeCode.EarliestTime()
        pts = mesh.GetPointsAttr().Get(first)
        counts = mesh.GetFaceVertexCountsAttr().Get(first)
        idx = mesh.GetFaceVertexIndicesAttr().Get(first)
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
    xf, m = check_transform(prim, mpu, invertible=True)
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
            if voxel and voxel > 0:       # a negative one is the range table's to report
                out += check_voxel_size(path, extent, float(voxel))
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
        bad = first_out_of_range(pv, vals)
        if bad is not None:
            out.append(Problem(path, pv, bad))
    return out


def check_voxel_size(path: str, extent: float, voxel: float) -> list[Problem]:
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


def check_volume(prim: Usd.Prim, reader: PropertyReader, mpu: float) -> list[Problem]:
    from usdfire.stage import files

    path = str(prim.GetPath())
    out, _m = check_transform(prim, mpu, invertible=True)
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


def first_out_of_range(name: str, values) -> str | None:
    """"value V at index I must be ..." for the first of ``values`` outside ``RANGES[name]``
    (:func:`usdfire.ranges.violation` once per distinct value), else None."""
    vals = np.asarray(values, dtype=np.float64).ravel()
    bad = [float(v) for v in np.unique(vals) if ranges.violation(name, float(v))]
    if not bad:
        return None
    mask = np.isin(vals, bad) | (np.isnan(vals) if any(np.isnan(bad)) else False)
    i = int(np.flatnonzero(mask)[0])
    return f"value {float(vals[i])!r} at index {i} {ranges.violation(name, float(vals[i]))}"
