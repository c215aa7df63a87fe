"""Invariants of the stable-fluids steps (docs/validation.md, "Stable fluids").

Grids are small (<= 24^3) so the file runs in seconds. Tolerances:
float32 storage gives ~1e-7 relative rounding per operation, so exact
identities are checked to 1e-6 and solver results to their stated residual.
"""
import numpy as np
import pytest

from usdfire.backend import Float, dr, from_numpy
from usdfire.fluid import stencil as st
from usdfire.fluid.advect import advect_scalar, advect_velocity
from usdfire.fluid.diffuse import diffuse_field
from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.project import divergence, project

BCS = ("fixed", "periodic")


def _random_vel(g, seed=0):
    rng = np.random.default_rng(seed)
    vel = tuple(st.zero_walls(g, from_numpy(Float, rng.standard_normal(g.n)), c) for c in range(3))
    dr.eval(*vel)
    return vel


def _np(a, g):
    return np.array(a).reshape(g.shape)


@pytest.mark.parametrize("bc", BCS)
def test_projection_divergence_at_tolerance(bc):
    # max|div u| h / max|u| after projection: the CG stops at ||r||/||b|| <= 1e-5, and
    # the max-norm of the residual is bounded by its 2-norm, so 1e-4 leaves float32 headroom.
    g = FluidGrid(shape=(20, 16, 12), h=0.1, lo=(0.0, 0.0, 0.0), boundary=bc)
    vel = _random_vel(g)
    d0 = np.abs(np.array(divergence(g, vel))).max() * g.h
    u, q, stats = project(g, vel, tol=1e-5)
    assert stats.residual <= 1e-5
    umax = max(np.abs(np.array(c)).max() for c in u)
    d = np.abs(np.array(divergence(g, u))).max() * g.h / umax
    assert d0 > 1.0          # the random field was far from divergence-free
    assert d < 1e-4


@pytest.mark.parametrize("bc", BCS)
def test_projection_is_idempotent(bc):
    g = FluidGrid(shape=(16, 12, 10), h=0.2, lo=(0.0, 0.0, 0.0), boundary=bc)
    u, _, _ = project(g, _random_vel(g, 1), tol=1e-6)
    u2, _, _ = project(g, u, tol=1e-6)
    scale = max(np.abs(np.array(c)).max() for c in u)
    for a, b in zip(u, u2):  # projecting a divergence-free field changes it only at solver tolerance
        assert np.abs(np.array(a) - np.array(b)).max() < 1e-4 * scale


def test_projection_removes_a_gradient_field():
    g = FluidGrid(shape=(16, 12, 10), h=0.2, lo=(0.0, 0.0, 0.0), boundary="periodic")
    # a pure gradient field (of a smooth potential) projects to ~0
    rng = np.random.default_rng(3)
    phi = from_numpy(Float, rng.standard_normal(g.n))
    zero = tuple(dr.zeros(Float, g.n) for _ in range(3))
    from usdfire.fluid.project import subtract_gradient
    grad = subtract_gradient(g, zero, phi)          # = -grad(phi), zero normal flux on walls
    gp, _, _ = project(g, grad, tol=1e-6)
    gscale = max(np.abs(np.array(c)).max() for c in grad)
    assert max(np.abs(np.array(c)).max() for c in gp) < 1e-4 * gscale


@pytest.mark.parametrize("scheme", ["semi-lagrangian", "maccormack"])
@pytest.mark.parametrize("bc", BCS)
def test_zero_dt_and_zero_velocity_are_identity(scheme, bc):
    g = FluidGrid(shape=(12, 10, 8), h=0.1, lo=(0.0, 0.0, 0.0), boundary=bc)
    rng = np.random.default_rng(2)
    q = from_numpy(Float, rng.uniform(0, 1, g.n))
    vel = _random_vel(g)
    assert np.array_equal(np.array(advect_scalar(g, q, vel, 0.0, scheme)), np.array(q))
    zero = tuple(dr.zeros(Float, g.n) for _ in range(3))
    out = np.array(advect_scalar(g, q, zero, 0.7, scheme))
    np.testing.assert_allclose(out, np.array(q), atol=1e-6)
    for a, b in zip(advect_velocity(g, vel, 0.0, scheme), vel):
        assert np.array_equal(np.array(a), np.array(b))


@pytest.mark.parametrize("scheme", ["semi-lagrangian", "maccormack"])
def test_periodic_shift_wraps(scheme):
    # uniform velocity moving 3 cells per step in +x, 2 in -y: the exact solution is np.roll,
    # and the trace lands on sample points, so interpolation is exact (float32 rounding only).
    g = FluidGrid(shape=(16, 12, 8), h=0.5, lo=(-4.0, 0.0, 1.0), boundary="periodic")
    rng = np.random.default_rng(5)
    q = rng.uniform(0, 1, g.shape).astype(np.float32)
    dt = 0.25
    vel = (dr.full(Float, 3 * g.h / dt, g.n), dr.full(Float, -2 * g.h / dt, g.n), dr.zeros(Float, g.n))
    out = from_numpy(Float, q)
    for _ in range(7):  # 21 cells in x: wraps past the boundary (16 cells)
        out = advect_scalar(g, out, vel, dt, scheme)
    expect = np.roll(np.roll(q, 21, axis=0), -14, axis=1)
    np.testing.assert_allclose(_np(out, g), expect, atol=1e-5)


# (a velocity component with fixed walls is not constant: its wall faces are 0)
@pytest.mark.parametrize("bc,lattice", [("fixed", None), ("periodic", None), ("periodic", 0),
                                        ("periodic", 2)])
def test_diffusion_keeps_constant_field(bc, lattice):
    g = FluidGrid(shape=(12, 10, 8), h=0.1, lo=(0.0, 0.0, 0.0), boundary=bc)
    c = dr.full(Float, 3.25, g.n)
    out, _ = diffuse_field(g, c, lattice, nu=0.5, dt=10.0)
    np.testing.assert_allclose(np.array(out), 3.25, rtol=1e-6)


def test_diffusion_of_a_fourier_mode_matches_the_discrete_closed_form():
    # periodic 7-point Laplacian: sin(k x) is an eigenvector of A = h²(−∇²) with eigenvalue
    # 2 − 2cos(k h); backward Euler divides the mode by 1 + (ν dt/h²)(2 − 2cos(k h)).
    g = FluidGrid(shape=(32, 4, 4), h=2 * np.pi / 32, lo=(0.0, 0.0, 0.0), boundary="periodic")
    x = g.cell_centres()[..., 0]
    k, nu, dt = 3.0, 0.2, 0.5
    w = np.sin(k * x).astype(np.float32)
    out, stats = diffuse_field(g, from_numpy(Float, w), None, nu, dt, tol=1e-7)
    factor = 1.0 / (1.0 + nu * dt / g.h ** 2 * (2 - 2 * np.cos(k * g.h)))
    np.testing.assert_allclose(_np(out, g), factor * w, atol=2e-6)


def test_huge_dt_stays_finite():
    # Stam's claim: every step is unconditionally stable — a dt 10^5 times the CFL limit
    # gives finite fields, and without sources the scalars stay within their initial range
    # (cooling is an exact exponential, advection interpolates or is clamped).
    from usdfire.fluid.solver import FluidParams, FluidSolver
    from usdfire.fluid.sources import Emitters
    for scheme in ("semi-lagrangian", "maccormack"):
        g = FluidGrid(shape=(12, 16, 12), h=0.1, lo=(0.0, 0.0, 0.0), boundary="fixed")
        s = FluidSolver(g, FluidParams(viscosity=0.01, buoyancy=0.5, cooling=0.5, scheme=scheme))
        s.set_velocity(*(_np(v, g) * 5 for v in _random_vel(g, 9)))
        c = g.cell_centres()
        blob = (np.linalg.norm(c - [0.6, 0.4, 0.6], axis=-1) < 0.3).astype(np.float32)
        s.set_scalars(density=blob, temperature=293.0 + 700.0 * blob)
        for dt in (1e3, 1e5):
            s.step(dt)
            for a in (*s.face_velocity(), s.density_array(), s.temperature_array()):
                assert np.all(np.isfinite(a))
            assert 293.0 - 1e-3 <= s.temperature_array().min() <= s.temperature_array().max() <= 993.0 + 1e-3
            assert -1e-6 <= s.density_array().min() and s.density_array().max() <= 1.0 + 1e-6
        e = Emitters.from_tuple((np.array([[0.6, 0.3, 0.6]]), [0.05], [1e-3], [[0.0, 2.0, 0.0]]))
        s.step(1e3, e)
        for a in (*s.face_velocity(), s.density_array(), s.temperature_array()):
            assert np.all(np.isfinite(a))


@pytest.mark.parametrize("bc", BCS)
def test_jacobi_sweeps_reduce_the_poisson_residual(bc):
    # Jacobi on the (semi-)definite 7-point Laplacian is a contraction on the non-constant
    # modes: the residual must fall; after 200 sweeps on 12³ by at least 2x (slowest mode
    # contracts by cos(π/12) ≈ 0.966 per sweep for fixed walls).
    from usdfire.fluid.linsolve import jacobi_sweep, neg_laplacian
    g = FluidGrid(shape=(12, 12, 12), h=0.1, lo=(0.0, 0.0, 0.0), boundary=bc)
    rng = np.random.default_rng(4)
    b = rng.standard_normal(g.n).astype(np.float32)
    b -= b.mean()
    b = Float(b)
    x = dr.zeros(Float, g.n)
    res = []
    for it in range(201):
        if it % 50 == 0:
            r = np.array(b - neg_laplacian(g, x, None))
            res.append(np.linalg.norm(r))
        x = jacobi_sweep(g, x, b)
    assert all(r1 < r0 for r0, r1 in zip(res, res[1:]))
    assert res[-1] < 0.5 * res[0]


@pytest.mark.parametrize("bc", BCS)
def test_multigrid_pcg_agrees_with_plain_cg(bc):
    # both solve the same singular system to ||r||/||b|| <= 1e-6; their zero-mean solutions
    # may differ by cond(A)·1e-6 relative at most — 1e-3 of max|q| is a loose, safe bound.
    from usdfire.fluid.multigrid import levels
    from usdfire.fluid.project import solve_pressure
    g = FluidGrid(shape=(16, 16, 16), h=0.1, lo=(0.0, 0.0, 0.0), boundary=bc)
    assert [lv.shape for lv in levels(g)] == [(16, 16, 16), (8, 8, 8), (4, 4, 4)]
    div = divergence(g, _random_vel(g, 7))
    q1, s1 = solve_pressure(g, div, tol=1e-6, multigrid=False)
    q2, s2 = solve_pressure(g, div, tol=1e-6, multigrid=True)
    assert s1.residual <= 1e-6 and s2.residual <= 1e-6
    assert s2.iterations < s1.iterations / 4
    a, b = np.array(q1), np.array(q2)
    assert np.abs(a - b).max() < 1e-3 * np.abs(a).max()


def _reference_trilinear(field: np.ndarray, lattice, X: np.ndarray) -> np.ndarray:
    """scipy trilinear on the padded lattice: cell axes extend with zero gradient,
    the face axis of a velocity component reads 0 on the upper wall."""
    from scipy.ndimage import map_coordinates
    shape = field.shape
    o = np.array([0.0 if a == lattice else 0.5 for a in range(3)])
    S = X - o
    data = field
    for a in range(3):
        top = shape[a] if a == lattice else shape[a] - 1
        S[:, a] = np.clip(S[:, a], 0.0, top)
    if lattice is not None:
        pad = [(0, 0)] * 3
        pad[lattice] = (0, 1)
        data = np.pad(field, pad)                 # the upper wall face, 0
    return map_coordinates(data.astype(np.float64), S.T, order=1, mode="nearest")


@pytest.mark.parametrize("shape", [(9, 7, 6), (5, 1, 4), (2, 3, 2)])
@pytest.mark.parametrize("lattice", [None, 0, 1, 2])
def test_trilinear_sample_matches_scipy_inside_and_outside_the_box(shape, lattice):
    g = FluidGrid(shape=shape, h=0.1, lo=(0.0, 0.0, 0.0), boundary="fixed")
    rng = np.random.default_rng(3)
    field = rng.random(shape).astype(np.float32)
    if lattice is not None:
        sl = [slice(None)] * 3
        sl[lattice] = 0
        field[tuple(sl)] = 0.0                    # the stored wall face
    X = rng.uniform(-1.5, 1.5, (4000, 3)) + rng.uniform(0, 1, (4000, 3)) * np.array(shape)
    X[:50] = np.floor(X[:50])                     # exactly on samples and cell corners
    Xf = np.ascontiguousarray(X.astype(np.float32))
    P = st.Array3f(*(Float(Xf[:, a]) for a in range(3)))
    got = np.asarray(st.sample(g, from_numpy(Float, field), lattice, P))
    ref = _reference_trilinear(field, lattice, Xf.astype(np.float64))
    np.testing.assert_allclose(got, ref, atol=2e-6)
    val, lo, hi = (np.asarray(v) for v in st.sample(g, from_numpy(Float, field), lattice, P, bounds=True))
    np.testing.assert_array_equal(val, got)
    assert np.all(lo <= val + 1e-6) and np.all(val <= hi + 1e-6)
    # a NaN position stays inside the grid (no out-of-range gather) and gives a finite value
    nanP = st.Array3f(Float([np.nan]), Float([0.5]), Float([0.5]))
    assert np.isfinite(np.asarray(st.sample(g, from_numpy(Float, field), lattice, nanP))).all()
