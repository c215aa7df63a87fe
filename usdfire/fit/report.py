"""What a fit shows at the end: the loss curve and a target / before / after
triptych, as PNGs (Pillow), written atomically."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from usdfire.stage.layers import current_umask


def _save(img, path: str | Path) -> str:
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.stem}.", suffix=".png", dir=dest.parent)
    os.close(fd)
    try:
        img.save(tmp, format="PNG")
        os.chmod(tmp, 0o666 & ~current_umask())    # mkstemp makes 0600; a report is a normal file
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return str(dest)


def to_srgb8(linear: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """(H, W, 3) linear RGB → 8-bit sRGB (clipped; ``exposure`` multiplies first)."""
    x = np.clip(np.asarray(linear, np.float64) * exposure, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    return (s * 255.0 + 0.5).astype(np.uint8)


def loss_curve_png(losses: list[float], path: str | Path, size=(480, 300)) -> str:
    """The loss per iteration on a log axis (relative squared error), as a PNG."""
    from PIL import Image, ImageDraw

    W, H = size
    L, R, T, B = 56, 12, 24, 34
    img = Image.new("RGB", size, (255, 255, 255))
    d = ImageDraw.Draw(img)
    v = np.log10(np.maximum(np.asarray(losses, float), 1e-12))
    lo, hi = float(np.floor(v.min())), float(np.ceil(v.max()))
    hi = hi if hi > lo else lo + 1
    d.rectangle([L, T, W - R, H - B], outline=(0, 0, 0))
    for e in range(int(lo), int(hi) + 1):
        y = H - B - (e - lo) / (hi - lo) * (H - B - T)
        d.line([L, y, W - R, y], fill=(225, 225, 225))
        d.text((6, y - 6), f"1e{e}", fill=(0, 0, 0))
    n = max(len(v) - 1, 1)
    pts = [(L + i / n * (W - L - R), H - B - (x - lo) / (hi - lo) * (H - B - T)) for i, x in enumerate(v)]
    d.line(pts, fill=(200, 60, 20), width=2)
    d.text((L, 6), "fit loss (relative squared error, log scale)", fill=(0, 0, 0))
    d.text((L, H - B + 8), f"iteration 0 .. {len(v) - 1}", fill=(0, 0, 0))
    return _save(img, path)


def triptych_png(target: np.ndarray, before: np.ndarray, after: np.ndarray, path: str | Path,
                 scale: int = 3) -> str:
    """Target | before (starting look) | after (fitted look), one shared exposure
    (the target's 99th percentile maps to white), labelled, each ``scale``× up."""
    from PIL import Image, ImageDraw

    p99 = float(np.percentile(target, 99.5))
    k = 1.0 / p99 if p99 > 0 else 1.0
    tiles = [Image.fromarray(to_srgb8(a, k)).resize((a.shape[1] * scale, a.shape[0] * scale),
                                                     Image.NEAREST) for a in (target, before, after)]
    w, h = tiles[0].size
    out = Image.new("RGB", (3 * w + 8, h + 18), (30, 30, 30))
    d = ImageDraw.Draw(out)
    for i, (t, name) in enumerate(zip(tiles, ("target", "before", "after"))):
        out.paste(t, (i * (w + 4), 18))
        d.text((i * (w + 4) + 4, 3), name, fill=(255, 255, 255))
    return _save(out, path)
