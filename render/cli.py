"""``usdfire render``: frames of a composed stage to PNG/EXR, plus a contact sheet.

The lead wires ``usdfire render STAGE -o out/frame.####.png --frames A:B --spp N
--resolution WxH [--camera /World/Cam]`` to :func:`render_main`.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np


def frame_path(pattern: str, frame: int) -> str:
    """Replace the run of ``#`` in ``pattern`` by the zero-padded frame number
    (``out/f.####.png`` → ``out/f.0012.png``); no ``#``: insert ``.NNNN`` before
    the extension."""
    m = re.search(r"#+", pattern)
    if m:
        return pattern[:m.start()] + f"{frame:0{len(m.group())}d}" + pattern[m.end():]
    p = Path(pattern)
    return str(p.with_name(f"{p.stem}.{frame:04d}{p.suffix}"))


def pick_variant(variant: str | None, force_scalar: bool) -> str:
    """``variant`` or the backend's (llvm_ad_rgb / cuda_ad_rgb); scalar variants
    are refused unless ``force_scalar`` (they run one ray at a time, and the
    layered-flames march is written for vectorised variants)."""
    from usdfire.backend import MITSUBA_VARIANT
    import mitsuba as mi

    v = variant or MITSUBA_VARIANT
    if v not in mi.variants():
        raise ValueError(f"Mitsuba variant {v!r} is not available; have {mi.variants()}")
    if v.startswith("scalar_") and not force_scalar:
        raise ValueError(f"Mitsuba variant {v!r} is scalar (one ray at a time, far too slow for "
                         f"ray-marched flames); use llvm_ad_rgb or cuda_ad_rgb, or pass "
                         f"force_scalar=True (--force-scalar) to insist")
    return v


def render_main(stage_path: str, output: str, frames: tuple[int, int] | None, spp: int,
                resolution: tuple[int, int], camera: str | None, force_scalar: bool = False,
                variant: str | None = None) -> int:
    """Render frames ``A..B`` (inclusive time codes; None = the stage's range) of
    ``stage_path`` to ``output`` (PNG or EXR by extension, ``####`` = frame).
    Returns 0 on success, 2 on bad input (message on stderr)."""
    try:
        import usdfire  # noqa: F401
        v = pick_variant(variant, force_scalar)
        import mitsuba as mi
        mi.set_variant(v)
        from pxr import Usd
        from tqdm import tqdm
        from render.frame import render_frame, save_image
        from render.stage_volumes import volumes_at

        if spp < 1:
            raise ValueError(f"--spp must be >= 1, got {spp}")
        w, h = resolution
        if w < 1 or h < 1:
            raise ValueError(f"--resolution must be positive, got {w}x{h}")
        if not Path(stage_path).exists():
            raise ValueError(f"{stage_path}: no such file")
        stage = Usd.Stage.Open(stage_path)
        if stage is None:
            raise ValueError(f"{stage_path}: USD could not open the stage")
        if frames is None:
            frames = (int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()))
        a, b = frames
        if b < a:
            raise ValueError(f"--frames {a}:{b}: end before start")
        from render.stage_volumes import missing_vdb_files
        missing = missing_vdb_files(stage, a, b)
        if missing:
            raise ValueError(f"{stage_path}: {len(missing)} .vdb file(s) of frames {a}:{b} are missing:\n  "
                             + "\n  ".join(missing[:20]) + ("\n  ..." if len(missing) > 20 else ""))
        if not str(output).lower().endswith((".png", ".exr")):
            raise ValueError(f"{output}: output must end in .png or .exr")
        for fr in tqdm(range(a, b + 1), desc="render", unit="frame"):
            img = render_frame(stage, float(fr), (w, h), spp=spp, camera=camera, seed=fr,
                               volumes=volumes_at(stage, float(fr)))
            out = frame_path(output, fr)
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            save_image(img, out)
        return 0
    except ValueError as e:
        print(f"usdfire render: {e}", file=sys.stderr)
        return 2


def contact_sheet(pngs: list[str], out_png: str, columns: int = 4, thumb_width: int = 240) -> str:
    """Tile PNG frames (resized to ``thumb_width``) into one PNG; returns its path."""
    import mitsuba as mi
    from render.scene import ensure_variant
    from render.frame import load_png

    ensure_variant()
    if not pngs:
        raise ValueError("contact_sheet: no images")
    thumbs = []
    for p in pngs:
        a = load_png(p)
        h = max(1, round(a.shape[0] * thumb_width / a.shape[1]))
        bmp = mi.Bitmap(a.astype(np.float32)).resample([thumb_width, h])
        thumbs.append(np.clip(np.array(bmp), 0, 255).round().astype(np.uint8))
    th = max(t.shape[0] for t in thumbs)
    cols = min(columns, len(thumbs))
    rows = -(-len(thumbs) // cols)
    sheet = np.zeros((rows * th, cols * thumb_width, 3), np.uint8)
    for i, t in enumerate(thumbs):
        r, c = divmod(i, cols)
        sheet[r * th:r * th + t.shape[0], c * thumb_width:(c + 1) * thumb_width] = t[..., :3]
    Path(out_png).parent.mkdir(parents=True, exist_ok=True)
    mi.Bitmap(sheet).write(str(out_png))
    return str(out_png)
