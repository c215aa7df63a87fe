"""The renderer over a composed stage: stage → plain records → :mod:`usdfire.render`.

The renderer (``usdfire.render``) takes the records of :mod:`usdfire.render_model`
and gives images; it never sees a ``Usd.Stage``. This module is the bridge for
callers that hold a stage: it reads each frame through
:mod:`usdfire.stage.render_read` and hands the records on.

* :func:`frame_source` — a function ``time -> RenderFrame`` over a stage; between
  two time samples of the flames it blends them (:func:`flames_between`), which is
  what motion blur asks for.
* :func:`render_layers`, :func:`render_frame` — the renderer's functions of the
  same names with a stage (or a ready :class:`~usdfire.render_model.RenderFrame`).
* :func:`volumes_at`, :func:`smoke_volumes`, :func:`voxel_volumes` — the
  simulated volumes of a frame as emissive volumes.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from usdfire.render import frame as _frame
from usdfire.render.motion import blend_flames
from usdfire.render.scene import FrameScene, scene_from_frame
from usdfire.render.units import RenderUnits
from usdfire.render.volume_records import smoke_from, volumes_from, voxel_from
from usdfire.render_model import FlameSkeletons, RenderFrame
from usdfire.stage import render_read


def flames_between(stage, time: float) -> FlameSkeletons:
    """The flames at any time code: between two time samples of the flames' points
    (:func:`usdfire.stage.render_read.flame_bracket`), the flames of both samples
    blended by :func:`usdfire.render.motion.blend_flames`."""
    t = float(time)
    bracket = render_read.flame_bracket(stage, t)
    if bracket is None:
        return render_read.read_flames(stage, t)[0]
    lo, hi = bracket
    a, _ = render_read.read_flames(stage, lo)
    b, _ = render_read.read_flames(stage, hi)
    return blend_flames(a, b, (t - lo) / (hi - lo))


def frame_source(stage, camera: str | None = None, blend: bool = False):
    """``time -> RenderFrame`` of ``stage`` seen from ``camera`` (a camera path, None
    for the first). ``blend``: flames between time samples are blended
    (:func:`flames_between`) rather than held."""
    def read(time: float) -> RenderFrame:
        frame = render_read.read_frame(stage, float(time), camera, with_flames=not blend)
        if blend:
            frame = replace(frame, flames=flames_between(stage, float(time)))
        return frame
    return read


def _source(stage, camera, motion_blur: float):
    if isinstance(stage, RenderFrame):
        return stage
    return frame_source(stage, camera, blend=motion_blur > 0)


def build_scene(stage, time: float, resolution: tuple[int, int] = (640, 360),
                camera: str | None = None, flame_light_scale: float = 1.0,
                max_flame_lights: int = 24) -> FrameScene:
    """The Mitsuba scene of ``stage`` (or a ready :class:`RenderFrame`) at ``time``."""
    frame = _frame.frame_at(_source(stage, camera, 0.0), time)
    return scene_from_frame(frame, resolution, flame_light_scale, max_flame_lights)


def render_layers(stage, time: float, resolution=(64, 48), spp: int = 16,
                  camera: str | None = None, volumes=None, options=None, **kw):
    """:func:`usdfire.render.frame.render_layers` of ``stage`` at time code ``time``.

    ``volumes``: a list of emissive volumes, or None for the stage's own
    (:func:`volumes_at`, read again at each motion-blur slice)."""
    opt = options or _frame.FrameOptions()
    if volumes is None:
        volumes = ((lambda tc: volumes_at(stage, tc)) if opt.motion_blur > 0
                   else ([] if isinstance(stage, RenderFrame) else volumes_at(stage, time)))
    return _frame.render_layers(_source(stage, camera, opt.motion_blur), time, resolution, spp,
                                volumes=volumes, options=opt, **kw)


def render_frame(stage, time: float, resolution=(64, 48), spp: int = 16,
                 camera: str | None = None, volumes=(), options=None, **kw) -> np.ndarray:
    """(H, W, 3) linear RGB of ``stage`` at ``time`` (the beauty of :func:`render_layers`);
    ``volumes`` default to none, as :func:`usdfire.render.frame.render_frame`'s do."""
    return render_layers(stage, time, resolution, spp, camera, volumes, options, **kw).rgb


def smoke_volumes(stage, time: float) -> list:
    """The ``<sim>/Smoke`` volumes of ``stage`` at ``time``."""
    return smoke_from(render_read.read_smoke(stage, time), RenderUnits(render_read.stage_units(stage)))


def voxel_volumes(stage, time: float) -> list:
    """The ``<sim>/Burn/<fuel>`` and ``<sim>/Particles`` volumes of ``stage`` at ``time``."""
    return voxel_from(render_read.read_voxel(stage, time), render_read.up_axis(stage),
                      RenderUnits(render_read.stage_units(stage)))


def volumes_at(stage, time: float) -> list:
    """Every simulated volume of the frame at ``time``."""
    return volumes_from(render_read.read_volumes(stage, time))
