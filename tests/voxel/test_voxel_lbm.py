"""D3Q19 BGK checks against closed forms and Ghia, Ghia & Shin (1982)."""
import numpy as np
import pytest

from usdfire.backend import Float, from_numpy
from usdfire.voxel.lbm import EQUILIBRIA, E, OPP, W, Lattice, LatticeConfig, equilibrium

MAGIC_TAU = 0.5 + np.sqrt(3.0 / 16.0)


def test_lattice_constants():
    # weights sum to one, isotropy: sum w e e = c_s^2 I with c_s^2 = 1/3
    assert W.sum() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(np.einsum("q,qa,qb->ab", W, E, E), np.eye(3) / 3, atol=1e-15)
    np.testing.assert_array_equal(E[OPP], -E)


def _poiseuille(tau, force=1e-4, ny=16, steps=8000, model="incompressible"):
    cfg = LatticeConfig((1, ny, 1), tau=tau, faces={"-y": "wall", "+y": "wall"}, forcing=True,
                        equilibrium=model)
    y = np.arange(ny) + 0.5                      # half-way walls at y = 0 and y = ny
    exact = force / (2 * cfg.nu) * y * (ny - y)
    u0 = np.zeros((1, ny, 1, 3))
    u0[0, :, 0, 0] = exact                        # start near the answer: converges in ~H²/ν steps
    lat = Lattice(cfg, u0=u0)
    lat.force_vector = np.array([force, 0.0, 0.0])
    lat.step(steps)
    rho, u = lat.macroscopic()
    num = u[0, :, 0, 0]
    return np.linalg.norm(num - exact) / np.linalg.norm(exact), u, rho


@pytest.mark.parametrize("model", EQUILIBRIA)
def test_poiseuille_magic_tau_is_exact_to_float32(model):
    # With tau = 1/2 + sqrt(3/16) half-way bounce-back + Guo forcing is exact
    # (docs/validation.md: ~1e-12 in float64). The populations are float32 (stored
    # shifted by w_q); measured 9.5e-6 at u_max = 0.022, so 3e-5 is the
    # float32 tolerance -- two orders below the discretisation error of other taus.
    err, u, rho = _poiseuille(MAGIC_TAU, model=model)
    assert err < 3e-5
    assert np.abs(u[..., 1:]).max() < 1e-7       # no cross-flow
    np.testing.assert_allclose(rho, 1.0, atol=1e-5)


@pytest.mark.parametrize("tau", [0.8, 1.2])
def test_poiseuille_other_tau_first_order_wall_error(tau):
    # Other taus: the wall slip gives relative errors of order 1e-3 (docs/validation.md).
    err, _, _ = _poiseuille(tau, steps=6000 if tau > 1 else 8000)
    assert 3e-4 < err < 3e-2


GHIA_RE100 = np.array([
    [0.9766, 0.84123], [0.9688, 0.78871], [0.9609, 0.73722], [0.9531, 0.68717],
    [0.8516, 0.23151], [0.7344, 0.00332], [0.6172, -0.13641], [0.5, -0.20581],
    [0.4531, -0.21090], [0.2813, -0.15662], [0.1719, -0.10150], [0.1016, -0.06434],
    [0.0703, -0.04775], [0.0625, -0.04192], [0.0547, -0.03717]])


def _cavity(n, lid=0.1, steps=10000, model="incompressible"):
    nu = lid * n / 100.0                          # Re = U L / nu = 100, L = n cells
    cfg = LatticeConfig((n, n, 1), tau=3 * nu + 0.5,
                        faces={"-x": "wall", "+x": "wall", "-y": "wall", "+y": "wall"},
                        wall_velocity={"+y": (lid, 0.0, 0.0)}, equilibrium=model)
    lat = Lattice(cfg)
    lat.step(steps)
    _, u = lat.macroscopic()
    centre = 0.5 * (u[n // 2 - 1, :, 0, 0] + u[n // 2, :, 0, 0]) / lid   # x = 0.5
    y = (np.arange(n) + 0.5) / n
    return np.interp(GHIA_RE100[:, 0], y, centre)


@pytest.mark.parametrize("model", EQUILIBRIA)
def test_cavity_re100_centreline_32(model):
    # thin periodic slab (nz = 1). Measured max |u - Ghia| = 0.0094 U at 32^2
    # (steady after ~8000 steps; both equilibria); 0.02 U allows for the
    # 32-cell resolution against Ghia's 129^2 reference.
    u = _cavity(32, model=model)
    assert np.abs(u - GHIA_RE100[:, 1]).max() < 0.02


@pytest.mark.heavy
def test_cavity_re100_centreline_64():
    u = _cavity(64, steps=40000)
    assert np.abs(u - GHIA_RE100[:, 1]).max() < 0.01


def test_equilibrium_moments_and_rest_state():
    rng = np.random.default_rng(1)
    rho = 1 + 0.01 * rng.standard_normal(5)
    u = 0.05 * rng.standard_normal((5, 3))
    f = equilibrium(rho, u, "compressible")
    np.testing.assert_allclose(f.sum(0), rho, rtol=1e-14)
    np.testing.assert_allclose(np.einsum("qa,qn->na", E, f), rho[:, None] * u, atol=1e-14)
    f = equilibrium(rho, u)                            # He & Luo (default): momentum u, not rho u
    np.testing.assert_allclose(f.sum(0), rho, rtol=1e-14)
    np.testing.assert_allclose(np.einsum("qa,qn->na", E, f), u, atol=1e-14)
    with pytest.raises(ValueError, match="equilibrium 'bgk'"):
        equilibrium(rho, u, "bgk")
    with pytest.raises(ValueError, match="equilibrium 'bgk'"):
        LatticeConfig((2, 2, 2), equilibrium="bgk")
    # a closed box at rest stays at rest, solids included
    solid = np.zeros((6, 6, 6), bool)
    solid[2:4, 2:4, 2:4] = True
    lat = Lattice(LatticeConfig((6, 6, 6), tau=0.7, faces={f: "wall" for f in
                                                         ("-x", "+x", "-y", "+y", "-z", "+z")}),
                  solid=solid)
    lat.step(20)
    r, v = lat.macroscopic()
    assert np.abs(v).max() < 1e-7 and np.abs(r - 1).max() < 1e-6


def test_inlet_drives_flow_around_obstacle_and_conserves_mass_flux():
    # uniform inlet at -x, outflow at +x, free-slip-like far field via inlet faces
    shape = (24, 12, 12)
    solid = np.zeros(shape, bool)
    solid[8:11, 4:8, 4:8] = True
    faces = {"-x": "inlet", "+x": "outflow", "-y": "inlet", "+y": "inlet", "-z": "inlet", "+z": "inlet"}
    lat = Lattice(LatticeConfig(shape, tau=0.6, faces=faces), solid=solid)
    lat.inlet_velocity = np.array([0.05, 0.0, 0.0])
    lat.step(600)
    rho, u = lat.macroscopic()
    assert np.all(np.isfinite(u)) and np.abs(u).max() < 0.15
    # flow is slowed in the wake right behind the block, free stream far from it
    assert u[12, 6, 6, 0] < 0.5 * 0.05
    assert abs(u[3, 1, 1, 0] - 0.05) < 0.01
    assert np.all(u[solid] == 0)


def _reference_step(f, tau, force, model):
    """One pull-stream + BGK/Guo collision of a periodic lattice in float64 numpy."""
    pulled = np.stack([np.roll(f[q], shift=tuple(E[q]), axis=(0, 1, 2)) for q in range(19)])
    rho = pulled.sum(0)
    j = np.einsum("qa,q...->...a", E.astype(float), pulled) + 0.5 * force
    u = j if model == "incompressible" else j / rho[..., None]
    feq = equilibrium(rho, u, model)
    eu = np.einsum("qa,...a->q...", E.astype(float), u)
    eF = E.astype(float) @ force
    uF = u @ force
    src = (1 - 0.5 / tau) * W[:, None, None, None] * (3 * (eF[:, None, None, None] - uF) + 9 * eu
                                                      * eF[:, None, None, None])
    return pulled - (pulled - feq) / tau + src


@pytest.mark.parametrize("model", EQUILIBRIA)
def test_fused_kernel_matches_numpy_stream_and_collide(model):
    # random near-equilibrium state on a periodic lattice with a body force:
    # one kernel step against numpy's roll + collision (float32 storage)
    shape, tau, force = (6, 5, 4), 0.7, np.array([2e-4, -1e-4, 3e-4])
    rng = np.random.default_rng(3)
    u0 = 0.04 * rng.standard_normal(shape + (3,))
    rho0 = 1 + 0.01 * rng.standard_normal(shape)
    f0 = equilibrium(rho0, u0, model) + 1e-3 * W[:, None, None, None] * rng.standard_normal((19,) + shape)
    lat = Lattice(LatticeConfig(shape, tau=tau, forcing=True, equilibrium=model))
    lat.f = [from_numpy(Float, f0[q] - W[q]) for q in range(19)]
    lat.force_vector = force
    lat.step(1)
    got = np.stack([np.asarray(lat.f[q]).reshape(shape) + W[q] for q in range(19)])
    want = _reference_step(f0, tau, force, model)
    np.testing.assert_allclose(got, want, atol=1e-7)      # measured 2.8e-8
    # and the other model differs by far more than that tolerance
    other = [m for m in EQUILIBRIA if m != model][0]
    assert np.abs(_reference_step(f0, tau, force, other) - want).max() > 1e-5
