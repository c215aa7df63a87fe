"""Stage → Mitsuba translation: camera conventions (a unit cube lands on the
pixels a pinhole projection predicts), triangulation, char, look validation."""
import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

import demo_stages as ds
from usdfire.render_stage import build_scene, render_frame
from usdfire.stage.render_read import read_flames
from usdfire.render import scene as sc
from usdfire.fields.triangulate import triangulate
from usdfire.stage.read import read_look


def _cube_stage(offset, eye, target, focal=50.0, h_ap=36.0):
    st = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y)
    c = UsdGeom.Cube.Define(st, "/World/Cube")
    c.GetSizeAttr().Set(1.0)
    UsdGeom.Xformable(c).AddTranslateOp().Set(Gf.Vec3d(*offset))
    UsdLux.DomeLight.Define(st, "/World/Dome").GetIntensityAttr().Set(1.0)
    cam = ds.add_camera(st, eye, target, focal=focal, h_ap=h_ap)
    return st, cam


def _project(points, cam_prim, W, H):
    """Pinhole projection with USD conventions (camera looks down -Z, +X right, +Y up)."""
    gc = UsdGeom.Camera(cam_prim).GetCamera(Usd.TimeCode.Default())
    M = np.array(gc.transform).T                   # camera-to-world, column vectors
    inv = np.linalg.inv(M)
    pc = points @ inv[:3, :3].T + inv[:3, 3]
    f_over_h = gc.focalLength / gc.horizontalAperture
    xn = f_over_h * pc[:, 0] / -pc[:, 2]          # in units of the film width
    yn = f_over_h * pc[:, 1] / -pc[:, 2]
    px = (0.5 + xn) * W
    py = 0.5 * H - yn * W                          # square pixels
    return px, py


@pytest.mark.parametrize("offset,eye,focal", [((0.6, 0.3, 0.0), (0.0, 0.0, 5.0), 50.0),
                                              ((-0.4, -0.2, 0.5), (1.0, 1.5, 4.0), 35.0)])
def test_unit_cube_lands_on_projected_pixels(offset, eye, focal):
    W, H = 96, 64
    st, cam = _cube_stage(offset, eye, (0, 0, 0), focal=focal)
    img = render_frame(st, 0.0, (W, H), spp=4, integrator_props={"hide_emitters": True})
    # a cube under a uniform dome has the same radiance on every face: pixels
    # at least half covered are above half the maximum
    lum = img.sum(-1)
    mask = lum > 0.5 * lum.max()
    corners = np.array(offset) + 0.5 * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1)
                                                 for k in (-1, 1)], float)
    px, py = _project(corners, cam.GetPrim(), W, H)
    ys, xs = np.nonzero(mask)
    # pixel coverage vs the projected bounding box of the corners: within 1 px
    # (pixel quantisation at the 50 % coverage threshold)
    assert xs.min() == pytest.approx(px.min(), abs=1.0)
    assert xs.max() + 1 == pytest.approx(px.max(), abs=1.0)
    assert ys.min() == pytest.approx(py.min(), abs=1.0)
    assert ys.max() + 1 == pytest.approx(py.max(), abs=1.0)


def test_triangulate_and_char_fraction():
    tris = triangulate(np.array([4, 3]), np.array([0, 1, 2, 3, 4, 5, 6]))
    np.testing.assert_array_equal(tris, [[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    b = sc.char_fraction(np.array([0.0, 10.0, np.inf, 22.0]), 12.0, 0.5, 24.0)  # 12 codes
    np.testing.assert_allclose(b, [1.0, 2 / 12, 0.0, 0.0])


def test_burnt_region_is_darker_than_unburnt():
    st = ds.burning_sphere_stage(n_flames=1)
    fs = build_scene(st, 1.0, (32, 24))
    import mitsuba as mi
    m = fs.scene_dict[fs.prim_keys["/World/Ball"]]
    vc = np.array(m.attribute_buffer("vertex_color")).reshape(-1, 3)
    P = np.array(mi.traverse(m)["vertex_positions"]).reshape(-1, 3)
    top = P[:, 1] > 1.95
    side = P[:, 1] < 0.5
    assert vc[top].mean() < 0.2 * vc[side].mean()
    np.testing.assert_allclose(vc[top], np.tile(sc.CHAR_COLOR, (top.sum(), 1)), atol=1e-6)


def test_look_validation_names_prim_and_attribute():
    st = ds.candle_stage()
    sim = st.GetPrimAtPath("/World/Fire")
    sim.CreateAttribute("fire:look:layerThresholds", Sdf.ValueTypeNames.FloatArray).Set([1.0, 2.0])
    sim.CreateAttribute("fire:look:layerColors", Sdf.ValueTypeNames.Color3fArray).Set(
        [(1, 1, 1), (1, 0.5, 0), (1, 0, 0)])
    with pytest.raises(ValueError, match=r"/World/Fire.*layerColors"):
        read_look(sim)
    sim.CreateAttribute("fire:look:isovalue", Sdf.ValueTypeNames.Float).Set(-1.0)
    sim.GetAttribute("fire:look:layerThresholds").Clear()
    sim.GetAttribute("fire:look:layerColors").Clear()
    with pytest.raises(ValueError, match=r"/World/Fire.*isovalue"):
        read_look(sim)


def test_flames_read_from_stage():
    st = ds.burning_sphere_stage(n_flames=7)
    fl, sim = read_flames(st, 1.0)
    assert len(fl) == 7 and sim == "/World/Fire"
    assert fl.widths.shape == (7,) and np.all(fl.widths > 0)
    assert np.all(fl.lengths > 0.1)
