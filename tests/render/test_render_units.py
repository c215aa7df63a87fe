"""The same burning scene authored in metres and in centimetres renders the same
picture: the flames' light on the floor comes from their emission as rendered
(radiance × projected area, stage units², so I / r² is unit free), and every
per-length quantity goes through :class:`usdfire.render.units.RenderUnits`.

Tolerances: relative RMSE ≤ 5 % over the image and the flame-lit floor within
5 % (the issue's numbers). The two renders use the same seed on geometry that
differs by a factor of 100 only, so what differs is float32 rounding (~1e-4)
and the field bake's voxel snapping; anything unit dependent (a 100× or
10⁴× factor) fails by orders of magnitude."""
from __future__ import annotations

import warnings

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdLux, UsdVol

import demo_stages as ds
from usdfire.render_stage import render_frame


def _scene(s: float, mpu: float, key: bool):
    """Three flames 6-9 cm long on a 60 cm floor, a camera 40 cm away, all lengths × s."""
    st = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, mpu)
    st.SetTimeCodesPerSecond(24.0)
    st.SetStartTimeCode(1); st.SetEndTimeCode(1)
    UsdGeom.Xform.Define(st, "/World")
    h = 0.3 * s
    ds.add_mesh(st, "/World/Floor", [[-h, 0, -h], [h, 0, -h], [h, 0, h], [-h, 0, h]], [[0, 3, 2, 1]],
                color=(0.5, 0.5, 0.5))
    sks, ws = [], []
    for k, (x, L) in enumerate(((-0.05, 0.07), (0.0, 0.09), (0.05, 0.06))):
        sks.append(ds.flame_skeleton([x * s, 0.0, 0.0], L * s, lean=(0.05, 0, 0), seed=k))
        ws.append(0.3 * L * s)
    ds.add_flames(st, sks, ws)
    if key:
        dl = UsdLux.DistantLight.Define(st, "/World/Key")
        dl.GetIntensityAttr().Set(0.2)
        dl.GetAngleAttr().Set(2.0)
        dl.GetNormalizeAttr().Set(True)          # irradiance = intensity
        UsdGeom.Xformable(dl).AddRotateXYZOp().Set(Gf.Vec3f(-60, 20, 0))
    ds.add_camera(st, eye=(0.0, 0.2 * s, 0.4 * s), target=(0.0, 0.03 * s, 0.0), focal=35.0)
    cam = UsdGeom.Camera(st.GetPrimAtPath("/World/Camera"))
    cam.GetClippingRangeAttr().Set(Gf.Vec2f(0.01 * s, 100.0 * s))
    return st


def _render(st):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return render_frame(st, 1.0, resolution=(64, 48), spp=16, seed=3)


def _compare(key: bool):
    m = _render(_scene(1.0, 1.0, key))
    cm = _render(_scene(100.0, 0.01, key))
    rel_rmse = float(np.sqrt(np.mean((m - cm) ** 2)) / np.sqrt(np.mean(m ** 2)))
    floor = (slice(36, 48), slice(0, 64))            # the floor in front of the flames
    fm, fc = m[floor].mean(), cm[floor].mean()
    return rel_rmse, fm, fc


def test_flames_light_the_floor_the_same_in_metres_and_centimetres():
    rel, fm, fc = _compare(key=False)
    assert fm > 1e-3, f"the flames light the floor (metre scene floor mean {fm:.2e})"
    assert rel <= 0.05, f"relative RMSE {rel:.3f}"
    assert abs(fc - fm) <= 0.05 * fm, (fm, fc)


def test_same_picture_with_a_key_light():
    rel, fm, fc = _compare(key=True)
    assert rel <= 0.05, f"relative RMSE {rel:.3f}"
    assert abs(fc - fm) <= 0.05 * fm, (fm, fc)


def test_smoke_extinction_is_per_metre():
    """A volume's extinction is converted per stage unit: the same smoke in a cm
    stage (100× the voxel size in units) has 1/100 the extinction per unit."""
    from usdfire.render.volume_records import SMOKE_EXTINCTION_PER_M, smoke_from
    from usdfire.model import Grid
    from usdfire.render_model import SmokeData
    from usdfire.render.units import RenderUnits

    d = np.full((4, 4, 4), 0.5)
    T = np.full((4, 4, 4), 300.0)
    vm = smoke_from([SmokeData("/S", Grid(d, 0.1, np.zeros(3)), Grid(T, 0.1, np.zeros(3)))], RenderUnits(1.0))[0]
    vc = smoke_from([SmokeData("/S", Grid(d, 10.0, np.zeros(3)), Grid(T, 10.0, np.zeros(3)))], RenderUnits(0.01))[0]
    np.testing.assert_allclose(vm.sigma_t, SMOKE_EXTINCTION_PER_M * 0.5, rtol=1e-6)
    np.testing.assert_allclose(vc.sigma_t * 100.0, vm.sigma_t, rtol=1e-6)
    assert UsdVol  # the Volume schema is what carries these grids on a stage
