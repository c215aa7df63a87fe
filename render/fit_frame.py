"""One fitted (frame, camera) from plain records: its Mitsuba scene and a
:class:`usdfire.render.fit_render.FitMarch` holding its baked field and its volumes,
grouped by what the look scales (smoke: exposure; flame particles: intensity;
the rest: nothing)."""
from __future__ import annotations

from dataclasses import dataclass

from usdfire.render_model import ParticleData, RenderFrame, VolumeFrame


@dataclass
class FitFrame:
    """``march`` (a FitMarch with the frame set), ``scene`` (its Mitsuba scene),
    ``look`` (the frame's starting look), ``has_smoke``, ``has_flames``,
    ``time``, ``camera`` (path or None)."""

    march: object
    scene: object
    look: object
    has_smoke: bool
    has_flames: bool
    time: float
    camera: str | None

    def basis(self, seed: int, spp: int, look=None):
        """:meth:`usdfire.render.fit_render.FitMarch.render_basis` of this frame; ``look``
        (default: the starting look) gives the layer thresholds."""
        start = self.march.look
        self.march.look = look if look is not None else start
        try:
            return self.march.render_basis(self.scene, seed=seed, spp=spp)
        finally:
            self.march.look = start

    def smooth(self, look_vars, thresholds, seed: int, spp: int, layer: str = "fire"):
        """:func:`usdfire.render.fit_thresholds.render_smooth` of this frame (taped, smoothed layers)."""
        from usdfire.render.fit_thresholds import render_smooth

        return render_smooth(self.march, self.scene, look_vars, thresholds, seed, spp, layer)


def fit_frame_from(frame: RenderFrame, volumes: VolumeFrame, resolution: tuple[int, int],
                   camera: str | None = None, integrator_props: dict | None = None) -> FitFrame:
    """The :class:`FitFrame` of a frame's records at ``resolution`` (width, height)."""
    import mitsuba as mi

    from usdfire.render.field import bake
    from usdfire.render.fit_render import FIXED, PARTICLES, SMOKE, FitMarch
    from usdfire.render.frame import field_params, reference_length
    from usdfire.render.scene import ensure_variant, scene_from_frame
    from usdfire.render.volume_records import smoke_from, voxel_from

    ensure_variant()
    fs = scene_from_frame(frame, tuple(resolution))
    scene = mi.load_dict(fs.scene_dict)
    baked = bake(fs.flames, field_params(fs.look)) if len(fs.flames) else None
    vols = smoke_from(volumes.smoke)
    groups = [SMOKE] * len(vols)
    for item, vol in zip(volumes.voxel, voxel_from(volumes.voxel, volumes.up_axis)):
        vols.append(vol)
        groups.append(PARTICLES if isinstance(item, ParticleData) else FIXED)
    march = FitMarch(integrator_props)
    march.set_frame(baked, fs.look, vols, reference_length(fs, baked), groups)
    return FitFrame(march, scene, fs.look, bool(volumes.smoke), baked is not None,
                    float(frame.time), camera)
