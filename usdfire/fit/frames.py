"""Stage → the fixed data of one fitted frame: Mitsuba scene, baked field,
volumes grouped by what the look scales, ready for :class:`render.fit_render.FitMarch`.

The stage is read through :mod:`usdfire.stage.render_read` (plain records);
everything after that is the renderer's, which never sees ``pxr``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class FitFrame:
    """One (frame, camera) of a fit: ``march`` (a FitMarch with the frame set),
    ``scene`` (its Mitsuba scene), ``look`` (the starting look), ``exposure0``
    (the exposure the smoke was baked with), ``has_smoke``, ``has_flames``."""

    march: object
    scene: object
    look: object
    exposure0: float
    has_smoke: bool
    has_flames: bool
    time: float
    camera: str | None

    def basis(self, seed: int, spp: int):
        return self.march.render_basis(self.scene, seed=seed, spp=spp)


def fit_frame(stage, time: float, resolution: tuple[int, int], camera: str | None = None,
              integrator_props: dict | None = None) -> FitFrame:
    """Read frame ``time`` of ``stage`` seen by ``camera`` (None: the first camera)
    at ``resolution`` (width, height) and set up its differentiable march."""
    import mitsuba as mi

    from render.field import bake
    from render.fit_render import FIXED, PARTICLES, SMOKE, FitMarch
    from render.frame import field_params, reference_length
    from render.scene import ensure_variant, scene_from_frame
    from render.stage_volumes import smoke_from, voxel_from
    from usdfire.render_model import ParticleData
    from usdfire.stage.render_read import read_frame, read_volumes

    ensure_variant()
    frame = read_frame(stage, float(time), camera)
    fs = scene_from_frame(frame, tuple(resolution))
    scene = mi.load_dict(fs.scene_dict)
    baked = bake(fs.flames, field_params(fs.look)) if len(fs.flames) else None
    vf = read_volumes(stage, float(time))
    vols = smoke_from(vf.smoke)
    groups = [SMOKE] * len(vols)
    for item, vol in zip(vf.voxel, voxel_from(vf.voxel, vf.up_axis)):
        vols.append(vol)
        groups.append(PARTICLES if isinstance(item, ParticleData) else FIXED)
    march = FitMarch(integrator_props)
    march.set_frame(baked, fs.look, vols, reference_length(fs, baked), groups)
    e0 = float(vf.smoke[0].exposure) if vf.smoke else float(fs.look.exposure)
    return FitFrame(march, scene, fs.look, e0, bool(vf.smoke), baked is not None,
                    float(time), camera)


def look_values(look) -> dict:
    """The look as the fitted attributes' plain values (for printing)."""
    return {"fire:look:intensity": float(look.intensity),
            "fire:look:layerColors": np.asarray(look.layer_colors, float).round(4).tolist(),
            "fire:look:exposure": float(look.exposure)}
