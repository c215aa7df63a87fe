"""Stage -> EmissiveVolume list: the simulated volumes of one frame, for the integrator.

Reads, on the composed stage (input + simulation layer), every ``UsdVol.Volume``
under a ``FireSimulation`` prim at a time code:

* ``<sim>/Smoke`` (stable fluids): ``density`` + ``temperature`` fields ->
  :func:`render.smoke.smoke_volume` (absorbing, scattering smoke and blackbody
  emission of hot gas, scaled by ``fire:look:exposure`` stops);
* ``<sim>/Burn/<fuel>`` (Voxel on Fire, remaining material) ->
  :func:`render.splat.material_volume`, wood-brown for combustible fuels and
  grey for non-combustible ones, lit by :func:`lit_material` (the integrator
  has no volume scattering yet, so the material's single scattering of the
  key and ambient light is baked as emission, without self-shadowing);
* ``<sim>/Particles`` (flame particles) -> :func:`render.splat.splat_particles`
  on a grid fitted around the particles.

VDB files are read through :mod:`usdfire.stage.vdb` (the one OpenVDB module).
"""
from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom, UsdVol

import usdfire  # noqa: F401
from usdfire import tokens as T
from usdfire.stage.naming import source_of
from usdfire.stage.read import read_look
from usdfire.stage.vdb import read_vdb
from render.volumes import EmissiveVolume


def _field_grid(volume: UsdVol.Volume, name: str, time: Usd.TimeCode):
    path = volume.GetFieldPath(name)
    if not path:
        return None
    field = UsdVol.OpenVDBAsset(volume.GetPrim().GetStage().GetPrimAtPath(path))
    asset = field.GetFilePathAttr().Get(time)
    if asset is None or not asset.resolvedPath:
        where = "" if asset is None else f" (file {asset.path!r} is missing)"
        raise ValueError(f"{path}.filePath: does not resolve at time {time}{where}")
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
        ev = smoke_volume(density, temperature, read_look(sim, validate=False).exposure)
        ev.name = str(prim.GetPath())
        out.append(ev)
    return out


#: material look: albedo of combustible (wood) and non-combustible (metal) voxel fuels
WOOD_ALBEDO = (0.45, 0.3, 0.18)
METAL_ALBEDO = (0.55, 0.57, 0.6)
#: light baked into material volumes: ambient + key · max(0, n·l), l tilted from the up axis
AMBIENT, KEY = 0.12, 0.9
#: radiance of one flame particle seen through its width, at fire:look:intensity = 1
PARTICLE_GLOW = 1.5


def lit_material(vol: EmissiveVolume, up: np.ndarray) -> EmissiveVolume:
    """Bake single scattering of a uniform ambient light and one key light from above
    (surface normal = −∇σ) into ``vol.emission``: L = σ · albedo · (ambient + key·max(0, n·l))."""
    sig = vol.sigma_t.astype(np.float64)
    grad = np.stack(np.gradient(sig), axis=-1)
    norm = np.linalg.norm(grad, axis=-1, keepdims=True)
    n = np.divide(-grad, norm, out=np.zeros_like(grad), where=norm > 1e-12)
    side = np.array([0.35, -0.5, 0.0]) if up[2] > 0.5 else np.array([0.35, 0.0, 0.5])
    light = up + side
    light /= np.linalg.norm(light)
    shade = AMBIENT + KEY * np.clip(n @ light, 0.0, None)
    albedo = np.broadcast_to(np.asarray(vol.albedo, np.float64), sig.shape + (3,))
    vol.emission = (sig[..., None] * albedo * shade[..., None]).astype(np.float32)
    return vol


def _combustible(burn: Usd.Prim) -> bool:
    """``fire:fuel:combustible`` of the fuel a ``Burn/<name>`` volume came from, found
    through its ``fire:source`` relationship (:mod:`usdfire.stage.naming`); True
    when it has none."""
    fuel = source_of(burn)
    if fuel is None or not fuel.HasAPI(T.FIRE_FUEL_API):
        return True
    attr = fuel.GetAttribute(T.FUEL_COMBUSTIBLE)
    return bool(attr.Get()) if attr else True


def voxel_volumes(stage: Usd.Stage, time: float) -> list[EmissiveVolume]:
    from render.splat import material_volume, splat_particles

    out = []
    t = Usd.TimeCode(float(time))
    up = np.array([0.0, 0.0, 1.0]) if UsdGeom.GetStageUpAxis(stage) == "Z" else np.array([0.0, 1.0, 0.0])
    for sim in (p for p in stage.Traverse() if p.GetTypeName() == T.FIRE_SIMULATION):
        burn = sim.GetChild(T.OUT_BURN)
        for prim in (burn.GetChildren() if burn else []):
            if not prim.IsA(UsdVol.Volume):
                continue
            g = _field_grid(UsdVol.Volume(prim), "density", t)
            if g is None:
                continue
            albedo = WOOD_ALBEDO if _combustible(prim) else METAL_ALBEDO
            out.append(lit_material(material_volume(g.data, g.origin, g.voxel_size, albedo=albedo,
                                                    name=str(prim.GetPath())), up))
        parts = sim.GetChild(T.OUT_PARTICLES)
        if not parts or not parts.IsA(UsdGeom.Points):
            continue
        pts = np.asarray(UsdGeom.Points(parts).GetPointsAttr().Get(t) or [], dtype=np.float64)
        if len(pts) == 0:
            continue
        widths = np.asarray(UsdGeom.Points(parts).GetWidthsAttr().Get(t), dtype=np.float64)
        temp = np.asarray(UsdGeom.PrimvarsAPI(parts).GetPrimvar("fire:temperature").Get(t), dtype=np.float64)
        voxel = max(float(np.median(widths)) / 3.0, float(np.ptp(pts, axis=0).max() + widths.max()) / 160.0)
        lo = pts.min(axis=0) - widths.max()
        shape = tuple(int(v) for v in np.ceil((pts.max(axis=0) + widths.max() - lo) / voxel) + 1)
        # splat emission is radiance per stage unit: scale by 1/width so one particle's
        # path (~ its width) carries radiance ~PARTICLE_GLOW × fire:look:intensity
        # (0 is allowed by the schema and turns the particles' glow off, as for flames)
        intensity = read_look(sim, validate=False).intensity
        gain = PARTICLE_GLOW * intensity / float(np.median(widths))
        out.append(splat_particles(pts, widths, temp, lo, voxel, shape, intensity=gain,
                                   name=str(parts.GetPath())))
    return out


def missing_vdb_files(stage: Usd.Stage, first: float, last: float) -> list[str]:
    """``<field prim>.filePath @ frame: file`` for every .vdb a simulated volume names in
    [first, last] that does not exist (e.g. a deleted ``fire_vdb/`` folder)."""
    from pathlib import Path

    from pxr import Sdf

    out = []
    for sim in (p for p in stage.Traverse() if p.GetTypeName() == T.FIRE_SIMULATION):
        for prim in Usd.PrimRange(sim):
            if not prim.IsA(UsdVol.OpenVDBAsset):
                continue
            attr = UsdVol.OpenVDBAsset(prim).GetFilePathAttr()
            samples = attr.GetTimeSamples()
            # the sample held at ``first`` (a static grid is written once, before the range) and every one in it
            times = sorted({float(first), *[t for t in samples if first <= t <= last]}) if samples \
                else [Usd.TimeCode.Default()]
            for t in times:
                asset = attr.Get(t)
                if asset is None or not asset.path:
                    continue
                if not asset.resolvedPath or not Path(asset.resolvedPath).is_file():
                    layer = attr.GetPropertyStack(t)[0].layer if attr.GetPropertyStack(t) else None
                    where = Sdf.ComputeAssetPathRelativeToLayer(layer, asset.path) if layer else asset.path
                    frame = "default" if isinstance(t, Usd.TimeCode) else f"{t:g}"
                    out.append(f"{prim.GetPath()}.filePath @ {frame}: {where}")
    return out


def volumes_at(stage: Usd.Stage, time: float) -> list[EmissiveVolume]:
    """Every simulated volume of the frame at ``time``."""
    return smoke_volumes(stage, time) + voxel_volumes(stage, time)
