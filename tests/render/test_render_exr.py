"""``usdfire render`` frames for compositing, through the CLI: the EXR's
channel list (float and half), alpha 0 on the sky and 1 on the floor, a
fire layer that is warm where the flames are and exactly zero where there is
no fire, PNG alpha, and bad options refused with nothing written."""
from pathlib import Path

import numpy as np
import pytest

import demo_stages as ds
from exr_header import exr_channels
from usdfire import cli

RES = "64x48"
BASE = {"R", "G", "B", "A", "fire.R", "fire.G", "fire.B", "albedo.R", "albedo.G", "albedo.B",
        "normal.R", "normal.G", "normal.B", "depth.Z"}


def _read(path):
    import mitsuba as mi
    from usdfire.render.scene import ensure_variant
    ensure_variant()
    bmp = mi.Bitmap(str(path))
    names = [bmp.struct_()[i].name for i in range(bmp.channel_count())]
    arr = np.array(bmp, dtype=np.float32)
    return {n: arr[..., i] for i, n in enumerate(names)}


@pytest.fixture(scope="module")
def sphere_usda(tmp_path_factory):
    d = tmp_path_factory.mktemp("exr")
    p = d / "sphere.usda"
    st = ds.burning_sphere_stage(n_flames=40)
    st.GetRootLayer().Export(str(p))
    q = d / "no_fire.usda"
    st = ds.burning_sphere_stage(n_flames=40)
    st.RemovePrim("/World/Fire")
    st.GetRootLayer().Export(str(q))
    return p, q


@pytest.fixture(scope="module")
def sphere_exr(sphere_usda, tmp_path_factory):
    out = tmp_path_factory.mktemp("exr_out") / "f.####.exr"
    assert cli.main(["render", str(sphere_usda[0]), "-o", str(out), "--frames", "1:1",
                     "--spp", "4", "--resolution", RES]) == 0
    return Path(str(out).replace("####", "0001"))


def test_exr_channel_list_float(sphere_exr):
    ch = exr_channels(str(sphere_exr))
    assert set(ch) == BASE
    assert set(ch.values()) == {"float"}


def test_exr_half_and_raw_layer(sphere_usda, tmp_path):
    out = tmp_path / "h.####.exr"
    assert cli.main(["render", str(sphere_usda[0]), "-o", str(out), "--frames", "1:1", "--spp", "2",
                     "--resolution", RES, "--half", "--denoise", "--aov", "raw"]) == 0
    ch = exr_channels(str(tmp_path / "h.0001.exr"))
    assert set(ch) == BASE | {"raw.R", "raw.G", "raw.B"}
    assert set(ch.values()) == {"half"}


def test_alpha_sky_zero_floor_one(sphere_exr):
    c = _read(sphere_exr)
    a = c["A"]
    # top corners: sky (the dome light); bottom row: the floor
    assert np.all(a[:4, :6] == 0.0) and np.all(a[:4, -6:] == 0.0)
    assert np.all(np.abs(a[-2:, :] - 1.0) < 1e-5)
    # the sky still shows the dome light in the beauty, not in alpha
    assert c["R"][:4, :6].mean() > 0
    assert np.all(c["depth.Z"][:4, :6] == 0) and np.all(c["depth.Z"][-2:, :] > 0)
    n = np.stack([c["normal.R"], c["normal.G"], c["normal.B"]], -1)
    assert np.all(n[:4, :6] == 0)
    floor_n = n[-2:].reshape(-1, 3).mean(0)          # the floor is y-up (the stage is Y up)
    assert floor_n[1] > 0.95


def test_fire_layer_warm_and_zero_without_fire(sphere_exr, sphere_usda, tmp_path):
    c = _read(sphere_exr)
    fire = np.stack([c["fire.R"], c["fire.G"], c["fire.B"]], -1)
    lum = fire.sum(-1)
    region = lum > 0.05 * lum.max()
    assert region.sum() >= 20
    m = fire[region].mean(0)
    assert m[0] > m[1] > m[2]                          # warm
    assert np.all(fire[:4, :6] == 0.0) and np.all(fire[-2:, :] == 0.0)   # sky corner, floor
    beauty = np.stack([c["R"], c["G"], c["B"]], -1)
    assert np.all(fire <= beauty + 1e-4)               # a part of the beauty
    # the same frame without the FireSimulation: the fire layer is exactly 0
    out = tmp_path / "n.####.exr"
    assert cli.main(["render", str(sphere_usda[1]), "-o", str(out), "--frames", "1:1", "--spp", "2",
                     "--resolution", RES]) == 0
    c0 = _read(tmp_path / "n.0001.exr")
    assert all(np.all(c0[k] == 0.0) for k in ("fire.R", "fire.G", "fire.B"))
    assert c0["R"].mean() > 0


def test_png_alpha(sphere_usda, tmp_path):
    import mitsuba as mi
    out = tmp_path / "p.####.png"
    assert cli.main(["render", str(sphere_usda[0]), "-o", str(out), "--frames", "1:1", "--spp", "2",
                     "--resolution", RES, "--alpha"]) == 0
    bmp = mi.Bitmap(str(tmp_path / "p.0001.png"))
    assert bmp.pixel_format() == mi.Bitmap.PixelFormat.RGBA
    a = np.array(bmp)[..., 3]
    assert np.all(a[:4, :6] == 0) and np.all(a[-2:, :] == 255)
    assert oct((tmp_path / "p.0001.png").stat().st_mode & 0o777) != oct(0o600)


@pytest.mark.parametrize("extra, out", [
    (["--half"], "x.####.png"),
    (["--aov", "beauty"], "x.####.exr"),
    (["--aov", "raw"], "x.####.exr"),                  # raw needs --denoise
    (["--motion-blur", "-1"], "x.####.exr"),
    (["--motion-blur", "9"], "x.####.exr"),
])
def test_bad_options_exit_2_nothing_written(sphere_usda, tmp_path, capsys, extra, out):
    code = cli.main(["render", str(sphere_usda[0]), "-o", str(tmp_path / out), "--frames", "1:1",
                     "--spp", "1", "--resolution", "8x6"] + extra)
    assert code == 2
    assert "usdfire render:" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
