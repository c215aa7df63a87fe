"""Writing frames: multi-layer EXR (linear float or half) and 8-bit PNG (RGB or RGBA).

Both go through Mitsuba's ``Bitmap`` and are written atomically: to a hidden
temporary file in the destination folder, then renamed over the target, so a
reader (a compositor watching the folder, a resumed farm job) never sees a
half-written frame.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from dataclasses import replace

import numpy as np

from usdfire.render.aov import FrameLayers


def _atomic_write(bmp, path: str) -> None:
    """``bmp.write`` to a temporary file beside ``path`` (same extension, so
    Mitsuba picks the same format), then ``os.replace`` onto ``path``."""
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.stem}.", suffix=dest.suffix, dir=dest.parent)
    os.close(fd)
    try:
        bmp.write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)          # mkstemp makes 0600; a frame is a normal file
        os.replace(tmp, dest)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_exr(layers: FrameLayers, path: str, half: bool = False) -> list[str]:
    """Every layer of ``layers`` as channels of one EXR (see :mod:`usdfire.render.aov`
    for the names); float32, or float16 with ``half`` (depth too: half keeps
    ~3 significant digits, enough for compositing depth, not for exact
    distances). Returns the channel names written."""
    import mitsuba as mi

    chans = layers.channels()
    names = [n for n, _ in chans]
    data = np.stack([p for _, p in chans], axis=-1)
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{path}: the frame holds non-finite values; not written")
    dtype = np.float16 if half else np.float32
    bmp = mi.Bitmap(np.ascontiguousarray(data.astype(dtype)), mi.Bitmap.PixelFormat.MultiChannel, names)
    _atomic_write(bmp, path)
    return names


def write_png(layers: FrameLayers, path: str, alpha: bool = False) -> None:
    """8-bit sRGB PNG of the beauty; RGBA with ``alpha`` (alpha stays linear)."""
    import mitsuba as mi

    # clamp first: Bitmap's float -> 8-bit sRGB conversion wraps values above ~4000
    # to 0 (a hot pixel turns blue or cyan instead of white)
    layers = replace(layers, rgb=np.clip(np.nan_to_num(layers.rgb, nan=0.0), 0.0, 1.0))
    if alpha:
        if layers.alpha is None:
            raise ValueError(f"{path}: --alpha needs the alpha layer (render with AOVs)")
        rgba = np.concatenate([layers.rgb, layers.alpha[..., None]], axis=-1)
        bmp = mi.Bitmap(np.ascontiguousarray(rgba, dtype=np.float32), mi.Bitmap.PixelFormat.RGBA)
        out = bmp.convert(mi.Bitmap.PixelFormat.RGBA, mi.Struct.Type.UInt8, srgb_gamma=True)
    else:
        bmp = mi.Bitmap(np.ascontiguousarray(layers.rgb, dtype=np.float32), mi.Bitmap.PixelFormat.RGB)
        out = bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True)
    _atomic_write(out, path)
