"""Simulated volumes of one frame (records) -> EmissiveVolume list, for the integrator.

:func:`usdfire.stage.render_read.read_volumes` reads, on the composed stage
(input + simulation layer), every ``UsdVol.Volume`` under a ``FireSimulation``
prim at a time code into the plain records of :mod:`usdfire.render_model`
(VDB files through :mod:`usdfire.stage.vdb`); :func:`volumes_from` turns them
into emissive volumes:

* ``<sim>/Smoke`` (stable fluids): ``density`` + ``temperature`` fields ->
  :func:`usdfire.render.smoke.smoke_volume` (absorbing, scattering smoke and blackbody
  emission of hot gas, scaled by ``fire:look:exposure`` stops);
* ``<sim>/Burn/<fuel>`` (Voxel on Fire, remaining material) ->
  :func:`usdfire.render.splat.material_volume`, wood-brown for combustible fuels and
  grey for non-combustible ones, lit by :func:`lit_material` (the integrator
  has no volume scattering yet, so the material's single scattering of the
  key and ambient light is baked as emission, without self-shadowing);
* ``<sim>/Particles`` (flame particles) -> :func:`usdfire.render.splat.splat_particles`
  on a grid fitted around the particles.
"""
from __future__ import annotations

import numpy as np

from usdfire.render_model import BurnData, ParticleData, SmokeData, VolumeFrame
from usdfire.render.units import RenderUnits
from usdfire.render.volumes import EmissiveVolume

#: extinction per metre: smoke per unit density, remaining material per unit
#: density, flame-particle splats per unit splat weight (converted to per stage
#: unit by :class:`usdfire.render.units.RenderUnits`, so a cm stage looks like a metre one)
SMOKE_EXTINCTION_PER_M = 10.0
MATERIAL_EXTINCTION_PER_M = 200.0
SPLAT_EXTINCTION_PER_M = 0.5



def smoke_from(data: list[SmokeData], units: RenderUnits = RenderUnits()) -> list[EmissiveVolume]:
    """Smoke records -> absorbing, scattering, glowing volumes (:func:`usdfire.render.smoke.smoke_volume`)."""
    from usdfire.render.smoke import smoke_volume

    out = []
    for sd in data:
        ev = smoke_volume(sd.density, sd.temperature, sd.exposure,
                          extinction=units.per_stage_unit(SMOKE_EXTINCTION_PER_M))
        ev.name = sd.path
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


def voxel_from(data: list, up_axis: str = "Y", units: RenderUnits = RenderUnits()) -> list[EmissiveVolume]:
    """BurnData -> lit material volumes, ParticleData -> splatted particles, in order."""
    from usdfire.render.splat import material_volume, splat_particles

    out = []
    up = np.array([0.0, 0.0, 1.0]) if up_axis == "Z" else np.array([0.0, 1.0, 0.0])
    for item in data:
        if isinstance(item, BurnData):
            g = item.density
            albedo = WOOD_ALBEDO if item.combustible else METAL_ALBEDO
            out.append(lit_material(material_volume(
                g.data, g.origin, g.voxel_size, albedo=albedo, name=item.path,
                density_scale=units.per_stage_unit(MATERIAL_EXTINCTION_PER_M)), up))
            continue
        assert isinstance(item, ParticleData), type(item)
        pts, widths, temp = item.points, item.widths, item.temperature
        voxel = max(float(np.median(widths)) / 3.0, float(np.ptp(pts, axis=0).max() + widths.max()) / 160.0)
        lo = pts.min(axis=0) - widths.max()
        shape = tuple(int(v) for v in np.ceil((pts.max(axis=0) + widths.max() - lo) / voxel) + 1)
        # splat emission is radiance per stage unit: scale by 1/width so one particle's
        # path (~ its width) carries radiance ~PARTICLE_GLOW × fire:look:intensity
        # (0 is allowed by the schema and turns the particles' glow off, as for flames)
        gain = PARTICLE_GLOW * item.intensity / float(np.median(widths))
        out.append(splat_particles(pts, widths, temp, lo, voxel, shape, intensity=gain, name=item.path,
                                   extinction=units.per_stage_unit(SPLAT_EXTINCTION_PER_M)))
    return out


def volumes_from(frame: VolumeFrame) -> list[EmissiveVolume]:
    """Every volume of a :class:`VolumeFrame`: smoke first, then the voxel fire's."""
    units = RenderUnits(frame.meters_per_unit)
    return smoke_from(frame.smoke, units) + voxel_from(frame.voxel, frame.up_axis, units)
