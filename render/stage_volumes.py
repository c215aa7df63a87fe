"""Stage -> EmissiveVolume list: the simulated volumes of one frame, for the integrator.

Reads, on the composed stage (input + simulation layer), every ``UsdVol.Volume``
under a ``FireSimulation`` prim at a time code:

* ``<sim>/Smoke`` (stable fluids): ``density`` + ``temperature`` fields ->
  :func:`render.smoke.smoke_volume` (absorbing, scattering smoke and blackbody
  emission of hot gas, scaled by ``fire:look:exposure`` stops);
* ``<sim>/Burn/<fuel>`` and ``<sim>/Particles`` (Voxel on Fire) ->
  :mod:`render.splat` when that module provides ``stage_volumes``.

VDB files are read through :mod:`usdfire.stage.vdb` (the one OpenVDB module).
"""
from __future__ import annotations

from pxr import Usd, UsdVol

import usdfire  # noqa: F401
from usdfire import tokens as T
from usdfire.stage.vdb import read_vdb
from render.volumes import EmissiveVolume


def _field_grid(volume: UsdVol.Volume, name: str, time: Usd.TimeCode):
    path = volume.GetFieldPath(name)
    if not path:
        return None
    field = UsdVol.OpenVDBAsset(volume.GetPrim().GetStage().GetPrimAtPath(path))
    asset = field.GetFilePathAttr().Get(time)
    if asset is None or not asset.resolvedPath:
        raise ValueError(f"{path}.filePath: {asset} does not resolve at time {time}")
    grid_name = field.GetFieldNameAttr().Get() or name
    grids = read_vdb(asset.resolvedPath)
    if grid_name not in grids:
        raise ValueError(f"{path}.fieldName: grid {grid_name!r} not in {asset.resolvedPath}")
    return grids[grid_name]


def smoke_volumes(stage: Usd.Stage, time: float) -> list[EmissiveVolume]:
    from render.smoke import smoke_volume

    out = []
    t = Usd.TimeCode(float(time))
    for sim in (p for p in stage.Traverse() if p.GetTypeName() == T.FIRE_SIMULATION):
        prim = sim.GetChild(T.OUT_SMOKE)
        if not prim or not prim.IsA(UsdVol.Volume):
            continue
        vol = UsdVol.Volume(prim)
        density, temperature = _field_grid(vol, "density", t), _field_grid(vol, "temperature", t)
        if density is None or temperature is None:
            continue
        exposure = sim.GetAttribute(T.LOOK_EXPOSURE).Get() or 0.0
        ev = smoke_volume(density, temperature, float(exposure))
        ev.name = str(prim.GetPath())
        out.append(ev)
    return out


def volumes_at(stage: Usd.Stage, time: float) -> list[EmissiveVolume]:
    """Every simulated volume of the frame at ``time``."""
    out = smoke_volumes(stage, time)
    try:
        from render.splat import stage_volumes as voxel_volumes
    except ImportError:
        voxel_volumes = None
    if voxel_volumes is not None:
        out += voxel_volumes(stage, time)
    return out
