"""CLI (frame patterns, variant refusal, files written) and the isosurface export."""
import numpy as np
import pytest
import trimesh

import demo_stages as ds
from usdfire.render import field as f
from usdfire.contact_sheet import contact_sheet
from usdfire.render_job import frame_path, render_main
from usdfire.render.marching import flame_isosurface


def test_frame_path_patterns():
    assert frame_path("out/f.####.png", 12) == "out/f.0012.png"
    assert frame_path("out/f.##.exr", 7) == "out/f.07.exr"
    assert frame_path("out/f.png", 3) == "out/f.0003.png"


def test_render_main_writes_png_and_exr_and_refuses_scalar(tmp_path, capsys):
    st = ds.candle_stage()
    path = tmp_path / "candle.usda"
    st.GetRootLayer().Export(str(path))
    assert render_main(str(path), str(tmp_path / "o/f.####.png"), (1, 1), 2, (24, 18), None) == 0
    assert render_main(str(path), str(tmp_path / "o/f.####.exr"), (1, 1), 2, (24, 18), None) == 0
    assert (tmp_path / "o/f.0001.png").stat().st_size > 0
    assert (tmp_path / "o/f.0001.exr").stat().st_size > 0
    assert render_main(str(path), str(tmp_path / "x.png"), (1, 1), 2, (24, 18), None,
                       variant="scalar_rgb") == 2
    assert "scalar" in capsys.readouterr().err
    assert render_main(str(tmp_path / "missing.usda"), str(tmp_path / "x.png"), None, 2,
                       (8, 8), None) == 1          # an input error, not a usage error (2)
    sheet = contact_sheet([str(tmp_path / "o/f.0001.png")] * 3, str(tmp_path / "sheet.png"),
                          columns=2, thumb_width=24)
    from usdfire.render.frame import load_png
    assert load_png(str(sheet)).shape == (4 + 2 * (18 + 4), 4 + 2 * (24 + 4),
                                          3)   # 2×2 tiles of 24×18 with 4 px gaps, no captions


def test_isosurface_of_straight_flame_is_closed_and_has_the_width():
    d, w, v = 0.4, 0.1, 4.0
    sk = np.stack([np.zeros(9), np.linspace(0, d, 9), np.zeros(9)], 1)
    fl = f.FlameSkeletons(points=sk, counts=[9], widths=[w])
    prm = f.FieldParams(isovalue=v, cutoff=0.12)
    pts, faces = flame_isosurface(fl, prm, voxel=w / 12)
    m = trimesh.Trimesh(pts, faces, process=True)
    assert m.is_watertight
    # diameter at mid-height: w by construction of the radial scale; the
    # marching-cubes surface is within one voxel of it
    near_mid = np.abs(pts[:, 1] - d / 2) < w / 24
    rad = np.linalg.norm(pts[near_mid][:, [0, 2]], axis=1)
    assert rad.mean() == pytest.approx(w / 2, abs=w / 12)
    # the field on the mesh vertices is v (trilinear interpolation error, 5 %)
    I = f.evaluate(fl, pts, prm)
    assert np.median(np.abs(I / v - 1)) < 0.05
