"""Target and mask images of a fit (``usdfire fit``): linear EXR (its beauty or its ``fire``
layer) or 8-bit PNG (sRGB decoded to linear), resampled to the fit's resolution.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

#: EXR channels of each layer a target may name (render.aov's names)
EXR_LAYERS = {"fire": ("fire.R", "fire.G", "fire.B"), "beauty": ("R", "G", "B")}


def _bitmap(path: str):
    import mitsuba as mi

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{path}: no such file")
    if p.suffix.lower() not in (".exr", ".png"):
        raise ValueError(f"{path}: a target or mask must be .exr (linear) or .png (sRGB)")
    try:
        return mi.Bitmap(str(p))
    except Exception as exc:          # noqa: BLE001  (Mitsuba raises RuntimeError for unreadable files)
        raise ValueError(f"{path}: cannot read the image ({exc})") from None


def _resample(a: np.ndarray, resolution) -> np.ndarray:
    import mitsuba as mi

    w, h = resolution
    if a.shape[1] == w and a.shape[0] == h:
        return a
    return np.array(mi.Bitmap(np.ascontiguousarray(a, np.float32)).resample([int(w), int(h)]),
                    dtype=np.float32).reshape(h, w, -1)


def load_target(path: str, resolution: tuple[int, int] | None, layer: str | None = None) -> tuple[np.ndarray, str]:
    """((H, W, 3) float32 linear RGB, layer) of a target image.

    ``layer``: ``"fire"`` or ``"beauty"``; None = the EXR's ``fire`` layer when it
    has one, else its beauty; a PNG is a beauty. ``resolution`` (width, height)
    resamples the image (None: keep its size)."""
    import mitsuba as mi

    if layer not in (None, "fire", "beauty"):
        raise ValueError(f"--target-layer must be fire or beauty, got {layer!r}")
    bmp = _bitmap(path)
    if path.lower().endswith(".png"):
        if layer == "fire":
            raise ValueError(f"{path}: a PNG has no fire layer (use an EXR, or --target-layer beauty)")
        rgb = np.array(bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False))
        layer = "beauty"
    else:
        names = [bmp.struct_()[i].name for i in range(bmp.channel_count())]
        a = np.array(bmp, dtype=np.float32).reshape(bmp.height(), bmp.width(), -1)
        want = layer or ("fire" if set(EXR_LAYERS["fire"]) <= set(names) else "beauty")
        missing = [c for c in EXR_LAYERS[want] if c not in names]
        if missing:
            raise ValueError(f"{path}: no {want} layer (channels {', '.join(missing)} missing; "
                             f"has {', '.join(names)})")
        rgb = np.stack([a[..., names.index(c)] for c in EXR_LAYERS[want]], axis=-1)
        layer = want
    rgb = np.asarray(rgb, np.float32)
    if not np.all(np.isfinite(rgb)):
        raise ValueError(f"{path}: the image holds non-finite values")
    if resolution is not None:
        rgb = _resample(rgb, resolution)
    return np.clip(rgb, 0.0, None), layer


def load_mask(path: str, resolution: tuple[int, int]) -> np.ndarray:
    """(H, W) float32 weights in [0, 1] of a mask image: its first channel, taken
    as stored (a PNG's 0..255 as 0..1, no sRGB decoding: a mask is coverage)."""
    bmp = _bitmap(path)
    a = np.array(bmp, dtype=np.float32).reshape(bmp.height(), bmp.width(), -1)
    if path.lower().endswith(".png"):
        a = a / 255.0
    m = _resample(a[..., :1], resolution)[..., 0]
    m = np.clip(m, 0.0, 1.0)
    if not np.any(m > 0):
        raise ValueError(f"{path}: the mask is empty (no pixel > 0)")
    return m
