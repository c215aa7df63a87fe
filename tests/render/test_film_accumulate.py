"""The film accumulated per pixel (render.film_accumulate) is Mitsuba's film.

``LayeredFlamesIntegrator.render`` forms the reconstruction filter's sums one
lane per pixel instead of splatting every sample with atomic adds. The same
samples go through the same filter weights, so the developed image must equal
Mitsuba's own ``render`` (the path switched off) to float round-off: the
tolerance is 1e-5 of the image's largest value (float32 sums of up to
25 × 64 terms in another order; a wrong weight, offset or channel is off by
far more). Checked for the Gaussian and tent filters, the AOV channels, an
RGBA film, a crop window and bands of rows, on a frame of flames lit by every
kind of light the scene translation makes and on a published-shaped layout
(references, instanceable copies, UsdLux lights); split into passes, the passes
add up.
"""
import numpy as np
import pytest

import demo_stages as ds
import layout_stage as ls
from usdfire.render.scene import ensure_variant

ensure_variant()
import mitsuba as mi  # noqa: E402

import usdfire.render.film_accumulate as film_accumulate  # noqa: E402
from usdfire.render.field import bake  # noqa: E402
from usdfire.render.frame import field_params, reference_length  # noqa: E402
from usdfire.render_stage import build_scene  # noqa: E402
from usdfire.stage.query import open_stage  # noqa: E402

REL_TOL = 1e-5


def _scene(res=(40, 30), rfilter="gaussian", pixel_format="rgb", crop=None, n_flames=30):
    fs = build_scene(ds.burning_sphere_stage(n_flames=n_flames), 1.0, res)
    film = fs.scene_dict["sensor"]["film"]
    film["rfilter"] = {"type": rfilter}
    film["pixel_format"] = pixel_format
    if crop:
        film.update(crop)
    baked = bake(fs.flames, field_params(fs.look))
    return fs, baked, mi.load_dict(fs.scene_dict)


def _integrator(fs, baked, **props):
    integ = mi.load_dict({"type": "layered_flames", **props})
    integ.set_frame(baked, fs.look, (), reference_length(fs, baked))
    return integ


def _both(monkeypatch, scene, integ, spp=16, seed=3):
    """(Mitsuba's render, the per-pixel render) of the same samples."""
    with monkeypatch.context() as m:
        m.setattr(film_accumulate, "applies", lambda sensor, develop, n_aovs=0: False)
        ref = np.array(mi.render(scene, integrator=integ, spp=spp, seed=seed))
    assert film_accumulate.applies(scene.sensors()[0], True, len(integ.aov_names()))
    got = np.array(mi.render(scene, integrator=integ, spp=spp, seed=seed))
    return ref, got


def _assert_same(ref, got):
    assert ref.shape == got.shape
    scale = float(np.abs(ref).max())
    assert scale > 0
    assert np.abs(got - ref).max() <= REL_TOL * scale, np.abs(got - ref).max() / scale


@pytest.mark.parametrize("rfilter", ["gaussian", "tent"])
def test_equals_mitsubas_film(monkeypatch, rfilter):
    fs, baked, scene = _scene(rfilter=rfilter)
    ref, got = _both(monkeypatch, scene, _integrator(fs, baked))
    _assert_same(ref, got)
    assert ref[..., :3].mean() > 0.01          # a lit frame, not an empty one


def test_published_layout(monkeypatch, tmp_path):
    """A set shaped like a published one (tests/render/layout_stage.py): a prop asset
    referenced as instanceable copies, a subdivision cage, one de-instanced burning copy
    with flames, a UsdLux DistantLight and DomeLight: the same image as Mitsuba's film."""
    st = open_stage(str(ls.write_layout(tmp_path, n=12, subdiv=1, burning=5)))
    fs = build_scene(st, 1.0, (48, 27))
    baked = bake(fs.flames, field_params(fs.look))
    scene = mi.load_dict(fs.scene_dict)
    ref, got = _both(monkeypatch, scene, _integrator(fs, baked))
    _assert_same(ref, got)
    assert ref.mean() > 0.01


def test_aovs_and_alpha(monkeypatch):
    fs, baked, scene = _scene(pixel_format="rgba")
    ref, got = _both(monkeypatch, scene, _integrator(fs, baked, aovs=True))
    assert got.shape[-1] == 4 + 12             # RGBA + the integrator's AOV channels
    _assert_same(ref, got)
    alpha = got[..., 3]
    assert 0.0 <= alpha.min() and alpha.max() <= 1.0 + 1e-6


def test_crop_window(monkeypatch):
    crop = {"crop_offset_x": 7, "crop_offset_y": 5, "crop_width": 21, "crop_height": 13}
    fs, baked, scene = _scene(res=(48, 36), crop=crop)
    ref, got = _both(monkeypatch, scene, _integrator(fs, baked))
    assert got.shape[:2] == (13, 21)
    _assert_same(ref, got)


def test_bands_of_rows(monkeypatch):
    """Sums formed by bands of 3 target rows (each with its 2 + 2 source rows) give the
    one-band image (and Mitsuba's)."""
    fs, baked, scene = _scene()
    integ = _integrator(fs, baked)
    monkeypatch.setattr(film_accumulate, "BAND_FLOATS", 40 * 25 * 4 * 7)   # 7 source rows
    assert film_accumulate.band_rows(40, 30, 2, 4) == 3
    ref, got = _both(monkeypatch, scene, integ)
    _assert_same(ref, got)


def test_passes_add_up(monkeypatch):
    """Split into passes (each seeded as Mitsuba seeds a pass: the strata of the
    16 samples dealt 4 to a pass), 4 passes of 4 spp are about as close to a 256 spp
    reference as one pass of 16, not 2x farther as one pass of 4 would be: median
    RMSE over 5 seeds (a single seed may meet a flame light's firefly), ratio in
    [0.75, 1.4] (measured 1.1: the passes lose the strata across passes)."""
    fs, baked, scene = _scene()
    integ = _integrator(fs, baked)
    ref = np.array(mi.render(scene, integrator=integ, spp=256, seed=99))

    def rmse(seed):
        img = np.array(mi.render(scene, integrator=integ, spp=16, seed=seed))
        return float(np.sqrt(np.mean((img - ref) ** 2))), img.mean()

    one = [rmse(s) for s in range(5)]
    w, h = 40, 30
    monkeypatch.setattr(film_accumulate, "PASS_FLOATS", w * h * 4 * 5)   # 4 spp of 5 floats
    assert film_accumulate.pass_spp(16, w * h, 5) == 4
    four = [rmse(s) for s in range(5)]
    ratio = np.median([r for r, _ in four]) / np.median([r for r, _ in one])
    assert 0.75 <= ratio <= 1.4, ratio
    assert abs(np.mean([m for _, m in four]) - ref.mean()) <= 0.02 * ref.mean()


def test_box_filter_keeps_mitsubas_render():
    fs, baked, scene = _scene(rfilter="box")
    assert not film_accumulate.applies(scene.sensors()[0], True)
    img = np.array(mi.render(scene, integrator=_integrator(fs, baked), spp=4))
    assert img.shape == (30, 40, 3) and np.isfinite(img).all()


def test_wide_filter_with_many_channels_keeps_mitsubas_render():
    """Lanczos (radius 3: 7 x 7 offsets) with the 12 AOVs would keep 49 x 16 = 784 sums a lane."""
    fs, baked, scene = _scene(rfilter="lanczos")
    sensor = scene.sensors()[0]
    assert film_accumulate.applies(sensor, True, 0)                 # 7 x 7 x 4 = 196
    assert not film_accumulate.applies(sensor, True, 12)


def test_pass_spp_divides_and_fits():
    assert film_accumulate.pass_spp(64, 960 * 540, 5) == 64
    assert film_accumulate.pass_spp(64, 1920 * 1080, 17) == 4
    for spp, npix, nf in ((64, 3840 * 2160, 17), (12, 10 ** 6, 40), (7, 10 ** 9, 5)):
        k = film_accumulate.pass_spp(spp, npix, nf)
        assert spp % k == 0 and k >= 1
        assert k == 1 or k * npix * nf <= film_accumulate.PASS_FLOATS
