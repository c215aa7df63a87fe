"""Render one frame of a composed stage: scene translation + field bake + march."""
from __future__ import annotations

import numpy as np

from render.scene import FrameScene, build_scene, ensure_variant
from render.field import FieldParams, bake
from usdfire.flames.skeleton import WIDTH_RATIO
import render.integrator as _integ  # noqa: F401  (registers "layered_flames")

import mitsuba as mi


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


def render_frame(stage, time: float, resolution=(64, 48), spp: int = 16, camera: str | None = None,
                 volumes=(), integrator_props: dict | None = None, seed: int = 0,
                 max_voxels: int = 6_000_000, flame_light_scale: float = 1.0) -> np.ndarray:
    """Render ``stage`` at time code ``time``; returns an (H, W, 3) float32 linear RGB image.

    ``volumes``: EmissiveVolume objects composited with the flames;
    ``integrator_props``: parameters of ``layered_flames`` (see its docstring).
    """
    ensure_variant()
    if spp < 1:
        raise ValueError(f"spp must be >= 1, got {spp}")
    fs = build_scene(stage, time, resolution, camera, flame_light_scale=flame_light_scale)
    fs.scene_dict["sensor"]["sampler"]["sample_count"] = int(spp)
    scene = mi.load_dict(fs.scene_dict)
    baked = bake(fs.flames, field_params(fs.look), max_voxels=max_voxels) if len(fs.flames) else None
    props = {"type": "layered_flames"}
    props.update(integrator_props or {})
    integ = mi.load_dict(props)
    integ.set_frame(baked, fs.look, volumes, reference_length(fs, baked))
    img = mi.render(scene, integrator=integ, spp=int(spp), seed=seed)
    return np.array(img, dtype=np.float32)[..., :3]


def save_image(img: np.ndarray, path: str) -> None:
    """PNG (sRGB, 8-bit) or EXR (linear float) by extension, through mi.Bitmap."""
    bmp = mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32), mi.Bitmap.PixelFormat.RGB)
    if str(path).lower().endswith(".exr"):
        bmp.write(str(path))
    else:
        bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True).write(str(path))


def load_png(path: str) -> np.ndarray:
    """8-bit sRGB PNG → (H, W, 3) uint8."""
    return np.array(mi.Bitmap(str(path)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8,
                                                 srgb_gamma=True))
