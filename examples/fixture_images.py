"""Render the synthetic test stages (a candle, a burning sphere; no simulation)
to examples/images/candle.png and burning_sphere.png (look at them!).

    .venv/bin/python -m examples.fixture_images [--spp 64] [--no-denoise]

The stages are the render tests' fixtures (``tests/render/demo_stages.py``).
Denoised (Open Image Denoise, box filter) unless ``--no-denoise``.
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "render"))

import demo_stages as ds  # noqa: E402  (test fixture, found through the path above)
from usdfire.render.frame import FrameOptions, save_image  # noqa: E402
from usdfire.render_stage import render_frame  # noqa: E402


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
