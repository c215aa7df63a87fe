"""``usdfire render --denoise`` through the CLI: at 4 spp the denoised beauty
has at most half the RMSE of the raw 4 spp beauty (kept in the same EXR with
``--aov raw``), both against a 1024 spp render of the same frame (its raw
layer: the same box filter, no denoiser). Burning sphere, 40 flames, 96×72
(~15 s on 2 quiet cores). Smaller frames are no test of the denoiser: at 64×48
it has too few pixels per feature (ratio ~0.8 there)."""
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
    return _frames(tmp_path_factory.mktemp("denoise"), "96x72", 1024)


def test_denoised_4spp_halves_the_rmse_vs_1024spp(frames):
    ref = _rgb(frames["ref"], "raw.")
    raw = _rgb(frames["lo"], "raw.")
    den = _rgb(frames["lo"])
    e_raw, e_den = _rmse(raw, ref), _rmse(den, ref)
    assert e_raw > 0
    # The fire layer is added back as rendered (not denoised), so its own 4 spp noise is a
    # floor under the denoised error: the multi-jittered sampler keeps it low (0.009 here,
    # 0.022 with independent samples, which made the ratio 0.52). Measured ratio 0.31.
    assert e_den <= 0.5 * e_raw, f"denoised RMSE {e_den:.4f} vs raw {e_raw:.4f}"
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
