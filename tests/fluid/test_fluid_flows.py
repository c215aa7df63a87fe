"""Whole-step checks: Taylor–Green decay, closed-box conservation, a buoyant plume.

Taylor–Green (docs/validation.md): u = −U cos(kx) sin(ky), v = U sin(kx) cos(ky) on a
periodic [0, 2π]² (one cell thick in z), k = U = 1. Its kinetic energy decays as
e^{−4νk²t}. Semi-Lagrangian advection adds a numerical viscosity of order U·h,
so the measured rate is 4k²(ν + ν_num) with ν_num ∝ h: we check that the rate is
above the physical one, that the excess halves when h halves (first order:
measured ratio 1.9, accepted 1.6–2.4), and that MacCormack's excess is below 40%
of semi-Lagrangian's (measured ~27%).
"""
import numpy as np
import pytest

from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.solver import FluidParams, FluidSolver


def _taylor_green_rate(n, nu, scheme, T=2.0, cfl=0.5):
    h = 2 * np.pi / n
    g = FluidGrid(shape=(n, n, 1), h=h, lo=(0.0, 0.0, 0.0), boundary="periodic")
    s = FluidSolver(g, FluidParams(viscosity=nu, buoyancy=0.0, cooling=0.0, scheme=scheme, trace="euler"))
    fx, fy = g.face_centres(0), g.face_centres(1)
    ux = -np.cos(fx[..., 0]) * np.sin(fx[..., 1])
    uy = np.sin(fy[..., 0]) * np.cos(fy[..., 1])
    s.set_velocity(ux, uy, np.zeros_like(ux))
    e0 = sum((a.astype(np.float64) ** 2).sum() for a in s.face_velocity())
    steps = int(round(T / (cfl * h)))
    for _ in range(steps):
        s.step(T / steps)
    u = s.face_velocity()
    e = sum((a.astype(np.float64) ** 2).sum() for a in u)
    # the flow keeps its shape: correlation with the initial mode
    corr = (u[0] * ux).sum() / np.sqrt((u[0] ** 2).sum() * (ux ** 2).sum())
    return -np.log(e / e0) / T, corr


def test_taylor_green_decay_rate_converges_first_order():
    nu = 0.05
    phys = 4 * nu
    r16, c16 = _taylor_green_rate(16, nu, "semi-lagrangian")
    r32, c32 = _taylor_green_rate(32, nu, "semi-lagrangian")
    assert c16 > 0.999 and c32 > 0.999
    assert r32 > phys and r16 > r32
    assert 1.6 < (r16 - phys) / (r32 - phys) < 2.4
    rm, cm = _taylor_green_rate(32, nu, "maccormack")
    assert cm > 0.999
    assert phys < rm and (rm - phys) < 0.4 * (r32 - phys)


def test_taylor_green_inviscid_loss_is_numerical_viscosity_of_order_Uh():
    # nu = 0: all decay is numerical; ν_num = rate / 4k² should be a fraction of U·h
    h = 2 * np.pi / 32
    rate, _ = _taylor_green_rate(32, 0.0, "semi-lagrangian")
    nu_num = rate / 4.0
    assert 0.05 * h < nu_num < 0.5 * h


def _box_mass_error(n, scheme, trace):
    from usdfire.backend import Float, from_numpy
    from usdfire.fluid import stencil as st
    from usdfire.fluid.advect import advect_scalar
    L = np.pi
    g = FluidGrid(shape=(n, n, 2), h=L / n, lo=(0.0, 0.0, 0.0), boundary="fixed")
    fx, fy = g.face_centres(0), g.face_centres(1)
    # cellular flow with zero normal velocity on every wall of [0, π]²
    ux = np.sin(fx[..., 0]) * np.cos(fx[..., 1])
    uy = -np.cos(fy[..., 0]) * np.sin(fy[..., 1])
    vel = tuple(st.zero_walls(g, from_numpy(Float, a), c)
                for c, a in enumerate((ux, uy, np.zeros_like(ux))))
    c = g.cell_centres()
    d0 = np.exp(-np.sum((c[..., :2] - [0.3 * L, 0.5 * L]) ** 2, -1) / (2 * (L / 10) ** 2)).astype(np.float32)
    steps = int(4.0 / g.h)
    d = from_numpy(Float, d0)
    for _ in range(steps):
        d = advect_scalar(g, d, vel, 4.0 / steps, scheme, trace)
    d = np.array(d)
    assert d.min() >= 0.0 and d.max() <= 1.0 + 1e-6   # bounded: no new extrema
    return d.sum() / d0.sum() - 1.0


def test_closed_box_keeps_smoke_up_to_the_schemes_error():
    # Semi-Lagrangian is not conservative; its mass error is first order in h at fixed CFL
    # (measured −8.1% at 16², −3.9% at 32² with the RK2 trace); MacCormack's is far smaller
    # (−0.15% at 32²). Accepted: SL error ratio 1.5–3 between 16² and 32², |SL 32²| < 6%,
    # |MacCormack 32²| < 1%.
    e16 = _box_mass_error(16, "semi-lagrangian", "rk2")
    e32 = _box_mass_error(32, "semi-lagrangian", "rk2")
    assert abs(e32) < 0.06
    assert 1.5 < abs(e16) / abs(e32) < 3.0
    assert abs(_box_mass_error(32, "maccormack", "rk2")) < 0.01


def _plume(buoyancy, up_speed, frames=12):
    from usdfire.model import MemorySink, Settings, SimInputs, StageInfo
    from usdfire.fluid.pipeline import simulate
    from usdfire.solver_params import fluid_params
    stage = StageInfo(path="", default_prim="World", up_axis="Z", meters_per_unit=0.01,
                      time_codes_per_second=24.0, start_time_code=1, end_time_code=frames)   # centimetres, Z up
    s = Settings(path="/World/Fire", start_time_code=1, end_time_code=frames, time_codes_per_second=24,
                 fluid_enabled=True, fluid_resolution=(12, 12, 20), fluid_buoyancy=buoyancy, fluid_cooling=0.5,
                 fluid_domain_min=np.array([-30.0, -30.0, 0.0]), fluid_domain_max=np.array([30.0, 30.0, 100.0]))
    src = np.array([[2.5, 2.5, 12.5]])   # a cell centre: the splat lands in one cell

    def emitters(t):
        return src, [1e6], [1e3], [[0.0, 0.0, up_speed]]

    sink = MemorySink()
    inp = SimInputs(stage=stage, settings=s)
    res = simulate(inp, fluid_params(inp), sink, emitters)
    return res, sink.get("volume", "Smoke")


def test_hot_plume_rises_and_pipeline_writes_placed_volumes():
    res, frames = _plume(1.0, 0.0)
    assert sorted(frames) == [float(c) for c in range(1, 13)]
    last = frames[12.0]["grids"]
    assert set(last) == {"density", "temperature", "vel"}
    d, T, v = last["density"], last["temperature"], last["vel"]
    h = 100.0 / 20
    assert d.voxel_size == pytest.approx(h) and d.data.shape == (12, 12, 20) and v.data.shape == (12, 12, 20, 3)
    np.testing.assert_allclose(d.origin, [-30 + h / 2, -30 + h / 2, h / 2])
    assert np.all(frames[1.0]["grids"]["density"].data == 0)  # the first frame is the initial state
    # buoyancy alone (no emitter momentum) lifts the smoke: compare with a cold-buoyancy run
    c = res.grid.cell_centres()

    def com(dd):
        return (c * dd[..., None]).sum(axis=(0, 1, 2)) / dd.sum()

    still, _ = _plume(0.0, 0.0)
    lifted = com(d.data)
    assert lifted[2] > com(still.density)[2] + 2 * h and lifted[2] > 12.5 + 2 * h
    assert np.hypot(lifted[0] - 2.5, lifted[1] - 2.5) < 0.5 * h   # stays on the source's axis
    assert v.data[..., 2].max() > 0 and T.data.max() > 293.0 and T.data.min() >= 293.0 - 1e-3


def test_disabled_fluid_writes_nothing_and_bad_settings_name_the_prim():
    from usdfire.model import MemorySink, Settings, SimInputs, StageInfo
    from usdfire.fluid.pipeline import simulate
    from usdfire.solver_params import fluid_params
    stage = StageInfo(path="", default_prim="World", up_axis="Y", meters_per_unit=1.0,
                      time_codes_per_second=24.0, start_time_code=1, end_time_code=3)
    s = Settings(path="/World/Fire", start_time_code=1, end_time_code=3, time_codes_per_second=24)
    sink = MemorySink()
    inp = SimInputs(stage=stage, settings=s)
    assert simulate(inp, fluid_params(inp), sink, lambda t: None) is None
    assert sink.records == {}
    s.fluid_enabled = True
    s.fluid_boundary = "open"
    with pytest.raises(ValueError, match=r"/World/Fire.*fire:fluid:boundary.*open"):
        simulate(inp, fluid_params(inp), sink, lambda t: None)
    s.fluid_boundary = "fixed"
    s.fluid_viscosity = -1.0
    with pytest.raises(ValueError, match=r"/World/Fire.*fire:fluid:viscosity"):
        simulate(inp, fluid_params(inp), sink, lambda t: None)
