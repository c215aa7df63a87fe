"""Image regression (candle, burning sphere) against committed references, and
the look: the flame region is warm (R > G > B) and brighter at its core.

Regenerate the references (after a deliberate look change, and look at them):
    PYTHONPATH=. .venv/bin/python tests/render/test_render_images.py
"""
from pathlib import Path

import numpy as np
import pytest

import demo_stages as ds
from usdfire.render.frame import load_png, save_image
from usdfire.render_stage import render_frame

REF = Path(__file__).parent / "reference"
RES = (64, 48)
SPP = 16
# Fixed seed → the same samples; differences come only from float/LLVM
# codegen differences between machines. A pixel fails when any channel is off
# by more than 12/255 (about the Monte-Carlo noise of one pixel at 16 spp);
# at most 2 % of the pixels may fail.
PIXEL_TOL = 12
FAIL_FRACTION = 0.02

CASES = {"candle": lambda: ds.candle_stage(),
         "burning_sphere": lambda: ds.burning_sphere_stage(n_flames=40)}


def _render(name):
    return render_frame(CASES[name](), 1.0, RES, spp=SPP, seed=7)


@pytest.mark.parametrize("name", sorted(CASES))
def test_image_matches_reference(name, tmp_path):
    out = tmp_path / f"{name}.png"
    save_image(_render(name), str(out))
    got = load_png(str(out)).astype(int)
    ref = load_png(str(REF / f"{name}.png")).astype(int)
    assert got.shape == ref.shape
    bad = np.any(np.abs(got - ref) > PIXEL_TOL, axis=-1)
    assert bad.mean() <= FAIL_FRACTION, f"{bad.mean():.3%} of pixels differ by > {PIXEL_TOL}/255"


def test_flame_is_warm_and_brighter_at_core():
    st = ds.candle_stage()
    with_f = render_frame(st, 1.0, RES, spp=SPP, seed=7)
    st.RemovePrim("/World/Fire")
    without = render_frame(st, 1.0, RES, spp=SPP, seed=7, flame_light_scale=0.0)
    flame = np.clip(with_f - without, 0, None)      # what the flame adds in front
    lum = flame.sum(-1)
    region = lum > 0.05 * lum.max()
    assert region.sum() >= 10
    mean = flame[region].mean(0)
    assert mean[0] > mean[1] > mean[2]
    # core (brightest 10 % of the region) vs rim (region pixels with a
    # neighbour outside the region)
    from scipy.ndimage import binary_erosion
    rim = region & ~binary_erosion(region)
    core = region & (lum >= np.quantile(lum[region], 0.9))
    assert lum[core].mean() > 3.0 * lum[rim].mean()


if __name__ == "__main__":
    REF.mkdir(exist_ok=True)
    for n in sorted(CASES):
        save_image(_render(n), str(REF / f"{n}.png"))
        print("wrote", REF / f"{n}.png")
