"""Wind basis fields: turbulence (curl noise), grid fields, buoyant flame wind."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from flames_helpers import inputs, wind
from usdfire.fields.wind import default_buoyancy, evaluate_basis, flame_wind


def _divergence(basis, x, t, h):
    div = np.zeros(x.shape[0])
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        div += (evaluate_basis(basis, x + e, t)[:, a] - evaluate_basis(basis, x - e, t)[:, a]) / (2 * h)
    return div


@pytest.mark.parametrize("freq,seed", [(1.0, 0), (3.0, 7)])
def test_turbulence_is_divergence_free(freq, seed):
    # Central differences have truncation error h^2 |k|^3 / 6 per term and
    # round-off ~ eps |V| / h. With |k| <= 1.3*2*pi*f and h = 1e-4/f both are
    # < 1e-6 * |k|, so |div V| must sit below 1e-5 * |k|*|V|; the same stencil
    # on the radial field (div = 2/r) shows it can see a divergence.
    b = wind("turbulence", speed=2.0, frequency=freq, seed=seed)
    x = np.random.default_rng(1).uniform(-2, 2, (2000, 3))
    h = 1e-4 / freq
    div = _divergence(b, x, 0.37, h)
    scale = 2.0 * 1.3 * 2 * np.pi * freq
    assert np.max(np.abs(div)) < 1e-5 * scale
    rad = wind("radial", speed=2.0)
    assert np.max(np.abs(_divergence(rad, x, 0.0, h))) > 1.0


def test_turbulence_rms_speed_and_seed():
    # The field is normalised to a space-averaged RMS of 1 (times b(t)). Over a
    # box 40 wavelengths wide with 40k points the sample mean of |V|^2 has a
    # relative spread of a few 1e-3 plus cross-term residue ~1/sqrt(modes*box):
    # 5% is a safe bound that still catches a wrong sqrt(2/M).
    b = wind("turbulence", speed=1.5, frequency=2.0, seed=3)
    x = np.random.default_rng(2).uniform(-10, 10, (40000, 3))
    v = evaluate_basis(b, x, 0.0)
    assert np.sqrt(np.mean(np.sum(v * v, axis=1))) == pytest.approx(1.5, rel=0.05)
    assert np.array_equal(v, evaluate_basis(wind("turbulence", speed=1.5, frequency=2.0, seed=3), x, 0.0))
    other = evaluate_basis(wind("turbulence", speed=1.5, frequency=2.0, seed=4), x, 0.0)
    assert np.mean(np.abs(other - v)) > 0.3


def test_turbulence_changes_smoothly_in_time():
    # dV/dt is bounded by sum |omega_m| |e_m| <= |k|max * U: a step of 1e-3 s
    # changes V by at most ~1e-3 * 2*pi*1.3*f*U, while a full second changes it by O(U).
    b = wind("turbulence", speed=1.0, frequency=1.0, seed=5)
    x = np.random.default_rng(3).uniform(-1, 1, (500, 3))
    v0 = evaluate_basis(b, x, 1.0)
    small = np.max(np.abs(evaluate_basis(b, x, 1.001) - v0))
    assert small < 1e-3 * 2 * np.pi * 1.3 * np.sqrt(2 * 32)
    assert np.mean(np.abs(evaluate_basis(b, x, 2.0) - v0)) > 0.2


def test_field_matches_scipy_trilinear_and_is_zero_outside():
    rng = np.random.default_rng(4)
    g = rng.normal(size=(6, 5, 4, 3)).astype(np.float32)
    m = np.eye(4)
    m[:3, :3] *= 0.25
    m[:3, 3] = [1.0, -0.5, 0.2]
    b = wind("field", speed=2.0, grid=g, grid_index_to_world=m)
    centres = [m[a, 3] + 0.25 * np.arange(g.shape[a]) for a in range(3)]
    ref = RegularGridInterpolator(centres, g.astype(np.float64))
    lo = np.array([c[0] for c in centres])
    hi = np.array([c[-1] for c in centres])
    x = rng.uniform(lo, hi, (300, 3))
    # float32 grid values interpolated in float64 on both sides: agreement to 1e-12
    assert np.allclose(evaluate_basis(b, x, 0.0), 2.0 * ref(x), atol=1e-12)
    outside = np.array([hi + 0.25, lo - 0.2, [lo[0], hi[1] + 0.3, lo[2]]])
    assert np.all(evaluate_basis(b, outside, 0.0) == 0.0)


def test_field_without_grid_names_the_prim():
    with pytest.raises(ValueError, match="/World/Wind.*fire:wind:file"):
        evaluate_basis(wind("field", field_file="missing.vdb"), np.zeros((1, 3)), 0.0)


def test_flame_wind_rises_in_still_air_and_adds_wind():
    inp = inputs([], up="Z")
    x = np.random.default_rng(5).normal(size=(10, 3))
    b = default_buoyancy(inp.gravity, 0.2)
    assert b == pytest.approx(np.sqrt(9.81 * 0.2), rel=1e-12)
    assert np.allclose(flame_wind(inp, x, 0.0, b), [0.0, 0.0, b])
    inp_y = inputs([], winds=[wind("uniform", (1, 0, 0), speed=0.5)], up="Y")
    assert np.allclose(flame_wind(inp_y, x, 0.0, 1.0), [0.5, 1.0, 0.0])
