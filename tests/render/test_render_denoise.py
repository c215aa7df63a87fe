"""``usdfire render --denoise`` through the CLI: at 4 spp the denoised beauty
has at most half the RMSE of the raw 4 spp beauty (kept in the same EXR with
``--aov raw``), both against a 1024 spp render of the same frame (its raw
layer: the same box filter, no denoiser). Burning sphere, 40 flames.

The issue's case (96×72, 1024 spp reference, ratio ≤ 0.5; ~15 s) is heavy.
The default suite runs a smaller variant: 64×48 against a 256 spp reference,
ratio ≤ 0.7 (at 64×48 the denoiser has few pixels per feature: ~0.55 against
1024 spp, and the reference's own noise adds to both errors)."""
import numpy as np
import pytest

import demo_stages as ds
from usdfire import cli


def _layers(path):
    import mitsuba as mi
    from usdfire.render.scene import ensure_variant
    ensure_variant()
    bmp = mi.Bitmap(str(path))
    arr = np.array(bmp, dtype=np.float32)
    names = [bmp.struct_()[i].name for i in range(bmp.channel_count())]
    return {n: arr[..., i] for i, n in enumerate(names)}


def _rgb(c, prefix=""):
    return np.stack([c[prefix + k] for k in "RGB"], -1)


def _rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


def _frames(d, res, ref_spp):
    st = ds.burning_sphere_stage(n_flames=40)
    st.GetRootLayer().Export(str(d / "s.usda"))
    out = {}
    for spp, name in ((4, "lo"), (ref_spp, "ref")):
        o = d / f"{name}.####.exr"
        assert cli.main(["render", str(d / "s.usda"), "-o", str(o), "--frames", "1:1", "--spp", str(spp),
                         "--resolution", res, "--denoise", "--aov", "raw"]) == 0
        out[name] = _layers(d / f"{name}.0001.exr")
    return out


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    return _frames(tmp_path_factory.mktemp("denoise"), "64x48", 256)


@pytest.mark.heavy
def test_denoised_4spp_halves_the_rmse_vs_1024spp(tmp_path):
    f = _frames(tmp_path, "96x72", 1024)
    e_raw, e_den = _errors(f)
    assert e_den <= 0.5 * e_raw, f"denoised RMSE {e_den:.4f} vs raw {e_raw:.4f}"


def _errors(frames):
    ref = _rgb(frames["ref"], "raw.")
    raw = _rgb(frames["lo"], "raw.")
    den = _rgb(frames["lo"])
    return _rmse(raw, ref), _rmse(den, ref)


def test_denoised_4spp_small(frames):
    ref = _rgb(frames["ref"], "raw.")
    raw = _rgb(frames["lo"], "raw.")
    den = _rgb(frames["lo"])
    e_raw, e_den = _rmse(raw, ref), _rmse(den, ref)
    assert e_raw > 0
    assert e_den <= 0.7 * e_raw, f"denoised RMSE {e_den:.4f} vs raw {e_raw:.4f}"
    # also on the displayed range (values clipped to [0, 1]): better, if less so
    clip = lambda a: np.clip(a, 0, 1)  # noqa: E731
    assert _rmse(clip(den), clip(ref)) < 0.8 * _rmse(clip(raw), clip(ref))


def test_denoise_keeps_the_fire_and_the_frame(frames):
    lo = frames["lo"]
    den, raw = _rgb(lo), _rgb(lo, "raw.")
    assert np.all(np.isfinite(den)) and den.min() >= 0
    # the mean brightness is kept (the denoiser removes noise, not light)
    assert abs(den.mean() - raw.mean()) < 0.15 * raw.mean()
    fire = _rgb(lo, "fire.")
    assert fire.max() > 0 and np.all(fire[:4, :6] == 0)
