"""UsdLux lights render the radiance the schema's formulas give.

A diffuse plane of albedo ρ = 0.5, lit from straight above and seen through a
narrow camera (2° field, at 45°, so the spot it sees is ~0.1 across), reflects
L_out = ρ/π · E. The schema's emission is in nits (intensity 1 = 1 nit):

* DistantLight of angular diameter 2θmax, radiance L: E = L π sin²θmax
  (normalize: L / (π sin²θmax), so E = intensity);
* SphereLight of radius r at height h, radiance L: E = L π r²/h² at the point
  below (normalize: L / (4π r²)).

Tolerance 3 %: the sampling noise of the mean of the spot at 64 spp is below
0.5 %, the spot's irradiance varies by < 1 % over its width (cos³ falloff), and
the far disc of a distant light is 1000 scene radii away (its direction varies
by 1e-3 rad over the scene)."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

import demo_stages as ds
from usdfire.render_stage import render_frame

RHO = 0.5
TOL = 0.03


def _plane_stage(up_axis="Y"):
    st = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    s = 4.0
    ds.add_mesh(st, "/World/Plane", [(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)], [(0, 3, 2, 1)],
                color=(RHO, RHO, RHO))
    ds.add_camera(st, (2.0, 2.0, 0.0), (0.0, 0.0, 0.0), focal=36.0 / (2 * math.tan(math.radians(1.0))))
    return st


def _down(light):
    UsdGeom.Xformable(light).AddRotateXOp().Set(-90.0)     # −Z (where the light travels) → −Y


def _spot(st, spp=64):
    img = render_frame(st, 0.0, resolution=(16, 16), spp=spp)
    return img[4:12, 4:12].reshape(-1, 3).mean(0)


@pytest.mark.parametrize("intensity,exposure,color,angle,normalize", [
    (50000.0, None, None, None, False),         # the schema's fallbacks: sunlight, 0.53°
    (2000.0, 2.0, None, 5.0, False),
    (3.0, None, None, 5.0, True),
    (4000.0, None, (1.0, 0.5, 0.25), 4.0, False),
    (0.7, None, None, 0.0, False),              # angle 0: a parallel light of irradiance L
])
def test_distant_light_closed_form(intensity, exposure, color, angle, normalize):
    st = _plane_stage()
    lt = UsdLux.DistantLight.Define(st, "/World/Sun")
    _down(lt)
    lt.GetIntensityAttr().Set(intensity)
    if exposure is not None:
        lt.GetExposureAttr().Set(exposure)
    if color is not None:
        lt.GetColorAttr().Set(Gf.Vec3f(*color))
    if angle is not None:
        lt.GetAngleAttr().Set(angle)
    if normalize:
        lt.GetNormalizeAttr().Set(True)
    a = lt.GetAngleAttr().Get()                  # the schema's fallback when not authored
    th = math.radians(a) / 2
    L = intensity * 2.0 ** (exposure or 0.0) * np.array(color or (1.0, 1.0, 1.0))
    E = L if (normalize or th == 0) else L * math.pi * math.sin(th) ** 2
    want = RHO / math.pi * E
    got = _spot(st)
    np.testing.assert_allclose(got, want, rtol=TOL)


def _sphere_stage(r, h, intensity, normalize=False, treatAsPoint=False):
    st = _plane_stage()
    lt = UsdLux.SphereLight.Define(st, "/World/Bulb")
    lt.GetRadiusAttr().Set(r)
    lt.GetIntensityAttr().Set(intensity)
    lt.GetNormalizeAttr().Set(normalize)
    lt.GetTreatAsPointAttr().Set(treatAsPoint)
    UsdGeom.Xformable(lt).AddTranslateOp().Set(Gf.Vec3d(0, h, 0))
    return st


@pytest.mark.parametrize("normalize", [False, True])
def test_sphere_light_closed_form(normalize):
    r, h, inten = 0.25, 1.0, 20.0
    st = _sphere_stage(r, h, inten, normalize=normalize)
    L = inten / (4 * math.pi * r * r) if normalize else inten
    want = RHO * L * r * r / (h * h)
    got = _spot(st)
    np.testing.assert_allclose(got, want, rtol=TOL)


def test_treat_as_point_keeps_the_spheres_power():
    """A treatAsPoint sphere is a point light of intensity L π r²: E = L π r² / h²."""
    r, h = 0.25, 1.0
    st = _sphere_stage(r, h, 20.0, treatAsPoint=True)
    np.testing.assert_allclose(_spot(st), RHO * 20.0 * r * r / h ** 2, rtol=TOL)


def _parallel_light_stage():
    """The plane under a DistantLight of intensity 1 and angle 0 (irradiance 1)."""
    st = _plane_stage()
    lt = UsdLux.DistantLight.Define(st, "/World/Sun")
    _down(lt)
    lt.GetIntensityAttr().Set(1.0)
    lt.GetAngleAttr().Set(0.0)
    return st, lt


def test_color_temperature_uses_usd_blackbody():
    st, lt = _parallel_light_stage()
    lt.GetEnableColorTemperatureAttr().Set(True)
    lt.GetColorTemperatureAttr().Set(3000.0)
    want = RHO / math.pi * np.array(UsdLux.BlackbodyTemperatureAsRgb(3000.0))
    np.testing.assert_allclose(_spot(st), want, rtol=TOL)


def test_camera_exposure_scales_the_image():
    st, _ = _parallel_light_stage()
    UsdGeom.Camera(st.GetPrimAtPath("/World/Camera")).GetExposureAttr().Set(1.0)
    np.testing.assert_allclose(_spot(st), 2.0 * RHO / math.pi, rtol=TOL)


def _latlong(path, w=64, h=32):
    """Black latlong map with red around +X (u = 0.25), green around +Z (u = 0.5)
    and blue around +Y (the top rows), as OpenEXR's latlong convention places them."""
    import mitsuba as mi

    img = np.zeros((h, w, 3), np.float32)
    img[h // 2 - 3:h // 2 + 3, w // 4 - 3:w // 4 + 3, 0] = 1.0
    img[h // 2 - 3:h // 2 + 3, w // 2 - 3:w // 2 + 3, 1] = 1.0
    img[:3, :, 2] = 1.0
    mi.Bitmap(img).write(str(path))
    return str(path)


def _look(st, target, up=(0, 1, 0)):
    cam = UsdGeom.Camera.Define(st, "/World/Camera")
    cam.GetFocalLengthAttr().Set(200.0)
    cam.GetHorizontalApertureAttr().Set(36.0)
    m = Gf.Matrix4d().SetLookAt(Gf.Vec3d(0, 0, 0), Gf.Vec3d(*target), Gf.Vec3d(*up)).GetInverse()
    UsdGeom.Xformable(cam).MakeMatrixXform().Set(m)


@pytest.mark.parametrize("target,channel", [((1, 0, 0), 0), ((0, 0, 1), 1), ((0, 1, 0.001), 2)])
def test_dome_texture_orientation(tmp_path, target, channel):
    """The dome's latlong texture is seen where the schema's convention puts it."""
    st = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(st, "Y")
    dome = UsdLux.DomeLight.Define(st, "/World/Dome")
    dome.GetTextureFileAttr().Set(Sdf.AssetPath(_latlong(tmp_path / "env.exr")))
    dome.GetTextureFormatAttr().Set("latlong")
    dome.GetIntensityAttr().Set(1.0)
    _look(st, target, up=(0, 0, 1) if channel == 2 else (0, 1, 0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        img = render_frame(st, 0.0, resolution=(8, 8), spp=4)
    c = img[3:5, 3:5].reshape(-1, 3).mean(0)
    assert c[channel] > 0.8 and np.delete(c, channel).max() < 0.05, c


def test_dome_pole_axis_z(tmp_path):
    """A DomeLight_1 with poleAxis Z: the top rows towards +Z, longitude 0 towards −Y."""
    st = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(st, "Z")
    dome = UsdLux.DomeLight_1.Define(st, "/World/Dome")
    dome.GetTextureFileAttr().Set(Sdf.AssetPath(_latlong(tmp_path / "env.exr")))
    dome.GetPoleAxisAttr().Set("Z")
    for target, up, channel in (((0, -1, 0), (0, 0, 1), 1), ((0, 0.001, 1), (0, 1, 0), 2)):
        _look(st, target, up)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            img = render_frame(st, 0.0, resolution=(8, 8), spp=4)
        c = img[3:5, 3:5].reshape(-1, 3).mean(0)
        assert c[channel] > 0.8 and np.delete(c, channel).max() < 0.05, (target, c)


def test_unsupported_features_warn_naming_the_light():
    from usdfire.render.lights import LightWarning

    st = _plane_stage()
    lt = UsdLux.SphereLight.Define(st, "/World/Spot")
    UsdLux.ShapingAPI.Apply(lt.GetPrim()).CreateShapingConeAngleAttr(30.0)
    col = UsdLux.LightAPI(lt).GetLightLinkCollectionAPI()
    col.CreateIncludeRootAttr(False)
    col.CreateIncludesRel().AddTarget("/World/Plane")
    with pytest.warns(LightWarning) as rec:
        render_frame(st, 0.0, resolution=(4, 4), spp=1)
    msgs = [str(w.message) for w in rec]
    assert any("/World/Spot" in m and "shaping" in m for m in msgs), msgs
    assert any("/World/Spot" in m and "light linking" in m for m in msgs), msgs


def test_no_light_warns():
    from usdfire.render.lights import LightWarning

    st = _plane_stage()
    with pytest.warns(LightWarning, match="no UsdLux light"):
        render_frame(st, 0.0, resolution=(4, 4), spp=1)


def test_fallbacks_come_from_the_schema():
    """Unauthored values are the schema registry's (e.g. DistantLight intensity 50000, angle 0.53)."""
    from usdfire.stage.lights import read_light

    st = Usd.Stage.CreateInMemory()
    d = UsdLux.DistantLight.Define(st, "/D").GetPrim()
    s = UsdLux.SphereLight.Define(st, "/S").GetPrim()
    reg = Usd.SchemaRegistry().FindConcretePrimDefinition
    tc = Usd.TimeCode.Default()
    ld = read_light(d, tc)
    want_i = reg("DistantLight").GetAttributeFallbackValue("inputs:intensity")
    assert ld.radiance[0] == pytest.approx(want_i) and ld.angle == pytest.approx(
        reg("DistantLight").GetAttributeFallbackValue("inputs:angle"))
    assert read_light(s, tc).radius == pytest.approx(reg("SphereLight").GetAttributeFallbackValue("inputs:radius"))


def test_rect_light_texture_orientation(tmp_path):
    """A RectLight's texture: u along the light's +X, the image's top row at +Y.
    The texture is red on its left half and green on its top half's right; the
    light faces a camera on its lit (−Z) side."""
    import mitsuba as mi

    img = np.zeros((16, 16, 3), np.float32)
    img[:, :8, 0] = 1.0                    # left half (u < 0.5): red
    img[:8, 8:, 1] = 1.0                   # top right quarter: green
    mi.Bitmap(img).write(str(tmp_path / "rect.exr"))
    st = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(st, "Y")
    lt = UsdLux.RectLight.Define(st, "/World/Panel")
    lt.GetWidthAttr().Set(2.0)
    lt.GetHeightAttr().Set(2.0)
    lt.GetTextureFileAttr().Set(Sdf.AssetPath(str(tmp_path / "rect.exr")))
    cam = UsdGeom.Camera.Define(st, "/World/Camera")
    cam.GetFocalLengthAttr().Set(18.0)
    cam.GetHorizontalApertureAttr().Set(36.0)
    cam.GetVerticalApertureAttr().Set(36.0)
    m = Gf.Matrix4d().SetLookAt(Gf.Vec3d(0, 0, -2.0), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 1, 0)).GetInverse()
    UsdGeom.Xformable(cam).MakeMatrixXform().Set(m)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = render_frame(st, 0.0, resolution=(16, 16), spp=4)
    # the camera looks along +Z: world −X is on the image's right, +Y at its top (the panel spans pixels 4-12)
    right_bottom, left_top, right_top = out[10, 10], out[6, 6], out[6, 10]
    assert right_bottom[0] > 0.8 and right_bottom[1] < 0.05, right_bottom        # x < 0, y < 0: red
    assert left_top[1] > 0.8 and left_top[0] < 0.05, left_top                   # x > 0, y > 0: green
    assert right_top[0] > 0.8 and right_top[1] < 0.05, right_top                # x < 0, y > 0: red
