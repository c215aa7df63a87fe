"""Motion blur: shutter slices, flames matched by ``fire:id`` between time
samples, and ``usdfire render --motion-blur`` through the CLI on a candle
whose flame moves sideways and a table top that slides (an animated
transform): blurred frames spread the flame and the moving edge, keep the
flame's light, and are unchanged when nothing moves."""
import numpy as np
import pytest

from pxr import Gf, Sdf, UsdGeom, Vt

import demo_stages as ds
from usdfire.render.field import FlameSkeletons
from usdfire.render.motion import blend_flames, shutter_times
from usdfire import cli


def _fl(xs, ids):
    pts = np.concatenate([[[x, 0, 0], [x, 1, 0]] for x in xs])
    return FlameSkeletons(points=pts, counts=np.full(len(xs), 2), widths=np.full(len(xs), 0.1), ids=np.array(ids))


def test_shutter_times_centred_and_spp_conserved():
    s = shutter_times(10.0, 1.0, 16)
    assert len(s) == 8 and sum(n for _, n in s) == 16
    ts = np.array([t for t, _ in s])
    assert abs(ts.mean() - 10.0) < 1e-9 and ts.min() > 9.5 and ts.max() < 10.5
    assert shutter_times(3.0, 0.0, 16) == [(3.0, 16)]
    assert sum(n for _, n in shutter_times(1.0, 0.5, 3)) == 3
    for bad in (-0.5, 5.0, float("nan")):
        with pytest.raises(ValueError, match="motion-blur"):
            shutter_times(1.0, bad, 4)


def test_blend_flames_by_id():
    a = _fl([0.0, 5.0], [1, 2])          # flame 2 dies after a
    b = _fl([1.0, 9.0], [1, 3])          # flame 3 is born before b
    q = blend_flames(a, b, 0.25)
    assert sorted(q.ids.tolist()) == [1, 2]
    one = q.points[2 * list(q.ids).index(1)]
    assert np.allclose(one, [0.25, 0, 0])
    q = blend_flames(a, b, 0.75)
    assert sorted(q.ids.tolist()) == [1, 3]
    assert np.allclose(q.points[2 * list(q.ids).index(1)], [0.75, 0, 0])
    # no ids, same topology: by index
    na = FlameSkeletons(points=a.points, counts=a.counts, widths=a.widths)
    nb = FlameSkeletons(points=b.points, counts=b.counts, widths=b.widths)
    assert np.allclose(blend_flames(na, nb, 0.5).points[0], [0.5, 0, 0])


def _moving_candle(path, dx_flame=0.02, dx_candle=0.0):
    """The candle with its flame at time codes 0, 1, 2 moving ``dx_flame`` per
    frame along x (same fire:id, so matched), the candle's mesh moving
    ``dx_candle`` per frame (an animated translate)."""
    st = ds.candle_stage()
    st.SetStartTimeCode(0); st.SetEndTimeCode(2)
    bc = UsdGeom.BasisCurves(st.GetPrimAtPath("/World/Fire/Flames"))
    pts1 = np.array(bc.GetPointsAttr().Get(1.0))
    pv = UsdGeom.PrimvarsAPI(bc.GetPrim()).CreatePrimvar(
        "fire:id", Sdf.ValueTypeNames.Int64Array, UsdGeom.Tokens.uniform)
    for t in (0.0, 1.0, 2.0):
        p = pts1 + [dx_flame * (t - 1.0), 0, 0]
        bc.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p.astype(np.float32)), t)
        bc.GetCurveVertexCountsAttr().Set(Vt.IntArray([len(p)]), t)
        bc.GetWidthsAttr().Set(Vt.FloatArray([0.018]), t)
        pv.Set(Vt.Int64Array([7]), t)
    op = UsdGeom.Xformable(st.GetPrimAtPath("/World/Candle")).AddTranslateOp()
    for t in (0.0, 1.0, 2.0):
        op.Set(Gf.Vec3d(dx_candle * (t - 1.0), 0, 0), t)
    st.GetRootLayer().Export(str(path))
    return st


def _render(usda, out, blur):
    args = ["render", str(usda), "-o", str(out), "--frames", "1:1", "--spp", "4",
            "--resolution", "48x36"] + (["--motion-blur", str(blur)] if blur else [])
    assert cli.main(args) == 0
    import mitsuba as mi
    from usdfire.render.scene import ensure_variant
    ensure_variant()
    bmp = mi.Bitmap(str(out).replace("####", "0001"))
    arr = np.array(bmp, dtype=np.float32)
    names = [bmp.struct_()[i].name for i in range(bmp.channel_count())]
    return {n: arr[..., i] for i, n in enumerate(names)}


def _fire(c):
    return c["fire.R"] + c["fire.G"] + c["fire.B"]


def _width(img):
    cols = img.max(axis=0)
    return int((cols > 0.1 * cols.max()).sum())


def _soft(alpha):
    return int(((alpha > 0.05) & (alpha < 0.95)).sum())


def test_motion_blur_spreads_a_moving_flame_and_mesh(tmp_path):
    usda = tmp_path / "c.usda"
    st = _moving_candle(usda, dx_flame=0.03, dx_candle=0.03)  # noqa: F841  (keeps the layer alive)
    sharp = _render(usda, tmp_path / "s.####.exr", 0)
    blur = _render(usda, tmp_path / "b.####.exr", 1.0)
    assert _width(_fire(blur)) >= _width(_fire(sharp)) + 3      # 3 cm of travel ≈ several pixels
    assert abs(_fire(blur).sum() - _fire(sharp).sum()) < 0.25 * _fire(sharp).sum()   # light kept
    # the candle's vertical edges smear: more pixels of fractional alpha
    assert _soft(blur["A"]) >= _soft(sharp["A"]) + 8


def test_motion_blur_leaves_still_frames(tmp_path):
    still = tmp_path / "still.usda"
    st = _moving_candle(still, dx_flame=0.0, dx_candle=0.0)  # noqa: F841
    a = _render(still, tmp_path / "a.####.exr", 0)
    b = _render(still, tmp_path / "c.####.exr", 1.0)
    assert np.abs(a["A"] - b["A"]).mean() < 0.03          # only the sampling noise differs
    assert abs(_fire(a).sum() - _fire(b).sum()) < 0.1 * _fire(a).sum()
