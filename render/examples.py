"""Write the README's example renders to examples/images/ (look at them!).

    .venv/bin/python -m render.examples [--spp 64] [--no-denoise]

Denoised (Open Image Denoise, box filter) unless ``--no-denoise``.
"""
from __future__ import annotations

import sys
from pathlib import Path

from render import demo_stages as ds
from render.frame import FrameOptions, render_frame, save_image


def main(spp: int = 64, out: str = "examples/images", denoise: bool = True) -> list[str]:
    Path(out).mkdir(parents=True, exist_ok=True)
    jobs = [("candle", ds.candle_stage(), (480, 360)),
            ("burning_sphere", ds.burning_sphere_stage(n_flames=120), (640, 480))]
    paths = []
    for name, st, res in jobs:
        p = str(Path(out) / f"{name}.png")
        save_image(render_frame(st, 1.0, res, spp=spp, options=FrameOptions(denoise=denoise)), p)
        paths.append(p)
        print("wrote", p)
    return paths


if __name__ == "__main__":
    spp = int(sys.argv[sys.argv.index("--spp") + 1]) if "--spp" in sys.argv else 64
    main(spp, denoise="--no-denoise" not in sys.argv)
