"""The examples runner (``make demo``): check, describe, simulate and render a shipped example.

    python -m examples.run examples/sphere [--frames 12:96:12] [--resolution 480x270] [--spp 16]

Run from the repository root (it assumes the ``examples/`` layout, so it is not
part of the installed package).

Writes ``out/<example>/fire.usd`` (+ its ``fire_vdb.<run>/``), one PNG per rendered
frame and ``contact_sheet.png``. Never writes inside ``examples/``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from usdfire import cli


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("example", help="an examples/<name> folder holding scene.usda")
    ap.add_argument("--out", default="out", help="output root (default: out)")
    ap.add_argument("--frames", default=None, help="A:B:STEP time codes to render (default: 4 frames)")
    ap.add_argument("--resolution", default="480x270")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--no-render", action="store_true", help="simulate only")
    ap.add_argument("--denoise", action="store_true", help="denoise the frames (Open Image Denoise)")
    args = ap.parse_args(argv)

    example = Path(args.example)
    scene = example / "scene.usda"
    out_dir = Path(args.out) / example.name
    out_dir.mkdir(parents=True, exist_ok=True)
    layer = out_dir / "fire.usd"

    print(f"== usdfire check {scene}")
    if cli.main(["check", str(scene)]) != 0:
        return 1
    print(f"== usdfire info {scene}")
    if cli.main(["info", str(scene)]) != 0:
        return 1
    print(f"== usdfire simulate {scene} -o {layer}")
    t0 = time.perf_counter()
    if cli.main(["simulate", str(scene), "-o", str(layer)]) != 0:
        return 1
    print(f"simulated in {time.perf_counter() - t0:.1f} s")
    if args.no_render:
        return 0

    from pxr import Usd

    from usdfire.contact_sheet import contact_sheet
    from usdfire.render_job import render_main

    stage = Usd.Stage.Open(str(layer))
    start, end = int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode())
    if args.frames:
        a, b, *step = (int(x) for x in args.frames.split(":"))
        frames = list(range(a, b + 1, step[0] if step else 1))
    else:
        step = max(1, (end - start) // 4)
        frames = list(range(start + step, end + 1, step))[:4]
    w, h = (int(v) for v in args.resolution.lower().split("x"))
    pngs = []
    t0 = time.perf_counter()
    for f in frames:
        pattern = str(out_dir / "frame.####.png")
        if render_main(str(layer), pattern, (f, f), args.spp, (w, h), None, overwrite=True,
                       denoise=args.denoise) != 0:
            return 1
        pngs.append(pattern.replace("####", f"{f:04d}"))
    sheet = out_dir / "contact_sheet.png"
    contact_sheet(pngs, str(sheet))
    print(f"rendered {len(frames)} frame(s) in {time.perf_counter() - t0:.1f} s -> {sheet}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
