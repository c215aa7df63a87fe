"""Render one frame's records: scene translation + field bake + march, and write
it (PNG, or multi-layer EXR with alpha and AOVs).

The frame comes as plain records (:class:`~usdfire.render_model.RenderFrame`), or
as a function ``time -> RenderFrame`` when motion blur needs the scene at several
times; reading a stage into records is :mod:`usdfire.render_stage`'s job.
:func:`render_frame` is the plain beauty (an array); :func:`render_layers`
gives every layer of :mod:`usdfire.render.aov` with the options of
:class:`FrameOptions` (AOVs, box filter + denoiser, motion blur), and
:func:`save_image` writes either.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from typing import Callable, Union

from usdfire.render.lights import rgb
from usdfire.render.scene import FrameScene, ensure_variant, scene_from_frame
from usdfire.render.field import FieldParams, bake
from usdfire.render_model import WIDTH_RATIO, RenderFrame
from usdfire.render.aov import FrameLayers, layers_from_film
import usdfire.render.integrator as _integ  # noqa: F401  (registers "layered_flames")

import mitsuba as mi


@dataclass
class FrameOptions:
    """What a frame holds and how it is written.

    ``aovs``: render the AOV layers (alpha, fire, albedo, normal, depth);
    ``alpha``: PNG with an alpha channel; ``half``: EXR as float16;
    ``denoise``: OIDN on the beauty (box filter, needs AOVs); ``keep_raw``:
    keep the noisy beauty as the ``raw`` layer; ``motion_blur``: shutter in
    frames (0 = off, ≤ 4); ``rfilter``: Mitsuba reconstruction filter, None =
    box when denoising, else the scene's (Gaussian).
    """

    aovs: bool = False
    alpha: bool = False
    half: bool = False
    denoise: bool = False
    keep_raw: bool = False
    motion_blur: float = 0.0
    rfilter: str | None = None

    @classmethod
    def for_output(cls, path: str, alpha: bool = False, half: bool = False, denoise: bool = False,
                   aov: list[str] | tuple = (), motion_blur: float = 0.0) -> "FrameOptions":
        """Options for writing ``path`` (EXR frames always carry the AOV layers)."""
        unknown = [a for a in aov if a != "raw"]
        if unknown:
            raise ValueError(f"--aov {unknown[0]!r}: unknown layer (have: raw)")
        exr = str(path).lower().endswith(".exr")
        if half and not exr:
            raise ValueError(f"--half applies to EXR output, not {path}")
        if "raw" in aov and not denoise:
            raise ValueError("--aov raw keeps the beauty before denoising: it needs --denoise")
        if "raw" in aov and not exr:
            raise ValueError(f"--aov raw needs an EXR output (a PNG has no layers), got {path}")
        from usdfire.render.motion import shutter_times

        shutter_times(0.0, float(motion_blur), 1)     # the shutter's range check, before any frame
        return cls(aovs=exr or alpha or denoise, alpha=alpha, half=half, denoise=denoise,
                   keep_raw="raw" in aov, motion_blur=float(motion_blur))


def field_params(look) -> FieldParams:
    """Field parameters for a look: cutoff = 3 % of the lowest layer threshold/isovalue."""
    low = float(min(look.isovalue, np.min(look.layer_thresholds)))
    return FieldParams(isovalue=float(look.isovalue), cutoff=0.03 * low)


def reference_length(fs: FrameScene, baked) -> float | None:
    w = fs.flames.widths
    if w is not None and np.any(w > 0):
        return float(np.median(w[w > 0]))
    if len(fs.flames):
        return float(np.median(fs.flames.lengths)) * WIDTH_RATIO   # the root width the simulation writes
    return None


def set_flame_light_power(fs: FrameScene, baked, integ, ref_length: float | None, scale: float = 1.0) -> None:
    """Give the flame lights of ``fs`` (:func:`usdfire.render.scene.flame_lights`: placed and
    weighted per flame) the flames' intensity as the integrator renders them
    (:func:`usdfire.render.units.flame_field_intensity` of the baked field, × ``scale``),
    shared in their weights' proportion."""
    keys = [k for k in fs.scene_dict if k.startswith("flame_light_")]
    if baked is None or baked.empty or not keys or not ref_length:
        return
    from usdfire.render.units import flame_field_intensity

    total = scale * flame_field_intensity(baked, fs.look, ref_length, integ.layer_emission,
                                          integ.layer_opacity, integ.cooling, integ.tip_color)
    w = np.array([np.mean(fs.scene_dict[k]["intensity"]["value"]) for k in keys])
    share = w / max(float(w.sum()), 1e-30)
    for k, f in zip(keys, share):
        fs.scene_dict[k]["intensity"] = rgb(total * f)


#: one frame's records, or a function giving them at any time code (motion blur)
FrameSource = Union[RenderFrame, Callable[[float], RenderFrame]]


def frame_at(source: FrameSource, time: float) -> RenderFrame:
    """The records of ``source`` at time code ``time``; a ready :class:`RenderFrame`
    holds its own time only."""
    if isinstance(source, RenderFrame):
        if float(time) != source.time:
            raise ValueError(f"a RenderFrame holds time {source.time:g} only, not {float(time):g} "
                             "(motion blur needs a function of time)")
        return source
    return source(float(time))


def _render_film(source, time, resolution, spp, volumes, integrator_props, seed,
                 max_voxels, flame_light_scale, aovs, rfilter) -> np.ndarray:
    """One ``mi.render`` at ``time``: (H, W, 3) beauty, or (H, W, 15) with AOVs."""
    fs = scene_from_frame(frame_at(source, time), resolution, flame_light_scale=flame_light_scale)
    fs.scene_dict["sensor"]["sampler"]["sample_count"] = int(spp)
    if rfilter:
        fs.scene_dict["sensor"]["film"]["rfilter"] = {"type": rfilter}
    baked = bake(fs.flames, field_params(fs.look), max_voxels=max_voxels) if len(fs.flames) else None
    props = {"type": "layered_flames"}
    props.update(integrator_props or {})
    if aovs:
        props["aovs"] = True
    integ = mi.load_dict(props)
    vols = volumes(time) if callable(volumes) else volumes
    ref = reference_length(fs, baked)
    set_flame_light_power(fs, baked, integ, ref, flame_light_scale)
    scene = mi.load_dict(fs.scene_dict)
    integ.set_frame(baked, fs.look, vols, ref)
    img = np.array(mi.render(scene, integrator=integ, spp=int(spp), seed=seed), dtype=np.float32)
    if fs.exposure_scale != 1.0:          # the camera's exposure scales what it records: beauty and fire
        img[..., :3] *= fs.exposure_scale
        if aovs:
            img[..., 3:6] *= fs.exposure_scale
    return img if aovs else img[..., :3]


def render_layers(source: FrameSource, time: float, resolution=(64, 48), spp: int = 16,
                  volumes=(), integrator_props: dict | None = None, seed: int = 0,
                  max_voxels: int = 6_000_000, flame_light_scale: float = 1.0,
                  options: FrameOptions | None = None) -> FrameLayers:
    """Render the frame of ``source`` at time code ``time`` with ``options`` → :class:`FrameLayers`.

    ``volumes``: a list of EmissiveVolume, or a callable ``time -> list`` (read
    again at each motion-blur slice). With motion blur the frame is the
    spp-weighted mean of the films of :func:`usdfire.render.motion.shutter_times`.
    """
    from usdfire.render.motion import shutter_times

    ensure_variant()
    opt = options or FrameOptions()
    if spp < 1:
        raise ValueError(f"spp must be >= 1, got {spp}")
    aovs = opt.aovs or opt.denoise or opt.alpha
    rfilter = opt.rfilter or ("box" if opt.denoise else None)
    slices = shutter_times(time, opt.motion_blur, spp)
    film = None
    for j, (t, n) in enumerate(slices):
        if n < 1:
            continue
        f = _render_film(source, t, resolution, n, volumes, integrator_props,
                         seed * len(slices) + j, max_voxels, flame_light_scale, aovs, rfilter)
        film = f * (n / spp) if film is None else film + f * (n / spp)
    layers = layers_from_film(film) if aovs else FrameLayers(rgb=film)
    if opt.denoise:
        from usdfire.render.denoise import denoise_layers
        layers = denoise_layers(layers, keep_raw=opt.keep_raw)
    return layers


def render_frame(source: FrameSource, time: float, resolution=(64, 48), spp: int = 16,
                 volumes=(), integrator_props: dict | None = None, seed: int = 0,
                 max_voxels: int = 6_000_000, flame_light_scale: float = 1.0,
                 options: FrameOptions | None = None) -> np.ndarray:
    """Render the frame of ``source`` at time code ``time``; returns an (H, W, 3)
    float32 linear RGB image.

    ``volumes``: EmissiveVolume objects composited with the flames;
    ``integrator_props``: parameters of ``layered_flames`` (see its docstring);
    ``options``: see :class:`FrameOptions` (the beauty of :func:`render_layers`).
    """
    return render_layers(source, time, resolution, spp, volumes, integrator_props, seed,
                         max_voxels, flame_light_scale, options).rgb


def save_image(img, path: str, options: FrameOptions | None = None) -> None:
    """Write an (H, W, 3) array or :class:`FrameLayers` atomically: PNG (sRGB,
    8-bit; RGBA with ``options.alpha``) or EXR (linear, every layer present;
    float16 with ``options.half``) by extension."""
    from usdfire.render.exr import write_exr, write_png

    opt = options or FrameOptions()
    layers = img if isinstance(img, FrameLayers) else FrameLayers(rgb=np.asarray(img, np.float32))
    if str(path).lower().endswith(".exr"):
        write_exr(layers, str(path), half=opt.half)
    else:
        write_png(layers, str(path), alpha=opt.alpha)


def load_png(path: str) -> np.ndarray:
    """8-bit sRGB PNG → (H, W, 3) uint8."""
    return np.array(mi.Bitmap(str(path)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8,
                                                 srgb_gamma=True))
