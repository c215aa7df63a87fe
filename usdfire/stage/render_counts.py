"""What a render job's frames hold, counted on the stage without building them:
the input of :func:`usdfire.render_preflight.estimate_render`.

Geometry from :func:`usdfire.stage.instances.geometry_counts` (unique meshes,
instance copies), flames from the sim's ``Flames`` curves, volumes from the
metadata of the VDB files the simulated volumes name (:func:`usdfire.stage.vdb.read_grid_info`,
no voxel read). The first and the last frame are counted and the larger kept
(geometry and volumes of a shot grow or shrink monotonically in practice).
"""
from __future__ import annotations

from pathlib import Path

from pxr import Usd, UsdGeom, UsdVol

from usdfire import tokens as T
from usdfire.preflight import available_memory
from usdfire.render_preflight import RenderEstimate, estimate_render
from usdfire.stage.instances import geometry_counts
from usdfire.stage.vdb import read_grid_info


def _volume_voxels(stage, tc) -> int:
    n = 0
    for sim in (p for p in stage.Traverse() if p.GetTypeName() == T.FIRE_SIMULATION):
        for prim in Usd.PrimRange(sim):
            if not prim.IsA(UsdVol.OpenVDBAsset):
                continue
            asset = UsdVol.OpenVDBAsset(prim).GetFilePathAttr().Get(tc)
            if asset is None or not asset.resolvedPath or not Path(asset.resolvedPath).is_file():
                continue
            name = UsdVol.OpenVDBAsset(prim).GetFieldNameAttr().Get()
            info = read_grid_info(asset.resolvedPath)
            grids = [info[name]] if name in info else list(info.values())
            n += sum(g.dense_voxels for g in grids)
    return n


def _has_flames(stage, tc) -> bool:
    for p in stage.Traverse():
        if p.IsA(UsdGeom.BasisCurves) and p.GetName() == T.OUT_FLAMES:
            c = UsdGeom.BasisCurves(p).GetCurveVertexCountsAttr().Get(tc)
            if c is not None and len(c):
                return True
    return False


def render_estimate(stage, frames: list[float], resolution: tuple[int, int], spp: int, aovs: bool = False,
                    max_voxels: int = 6_000_000) -> RenderEstimate:
    """The estimate of the largest of the first and last of ``frames``."""
    best = None
    codes = [frames[0], frames[-1]] if frames else [stage.GetStartTimeCode()]
    for t in sorted(set(float(f) for f in codes)):
        tc = Usd.TimeCode(t)
        g = geometry_counts(stage, t)
        est = estimate_render(frames=len(frames) or 1, mesh_triangles=[m[0] for m in g["meshes"]],
                              smooth=[m[1] for m in g["meshes"]], copies=g["copies"],
                              expanded_triangles=g["expanded_triangles"], resolution=resolution, spp=spp,
                              aovs=aovs, flames=_has_flames(stage, tc), max_voxels=max_voxels,
                              volume_voxels=_volume_voxels(stage, tc), available_bytes=available_memory())
        if best is None or est.memory_bytes > best.memory_bytes:
            best = est
    return best
