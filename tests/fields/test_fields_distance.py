"""Shell volume + fast marching distance against the exact sphere and scikit-fmm."""
import numpy as np
import pytest
import skfmm

from usdfire.fields import distance as dd


def _sphere(n, ramp=True):
    h = 2.0 / n
    c = -1 + (np.arange(n) + 0.5) * h
    X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
    R = np.sqrt(X ** 2 + Y ** 2 + Z ** 2)
    exact = 0.5 - R                                  # inside positive
    # a voxelized sphere whose density ramps over 3 voxels across r = 0.5
    dens = np.clip(0.5 + exact / (3 * h), 0, 1) if ramp else (R < 0.5).astype(float)
    return dens, exact, R, h


@pytest.mark.parametrize("n", [32, 64])
def test_fast_marching_error_on_sphere(n):
    # docs/validation.md: second-order FMM L1 ~0.05-0.06 h (first order 0.17-0.18 h).
    # Measured here: L1 over the ball R < 1 0.064 h (n=32) / 0.059 h (n=64),
    # Linf 0.19 h / 0.22 h. Tolerances: L1(R<1) <= 0.07 h, Linf <= 0.3 h, and
    # no better than 0.03 h (an exact field would fail loudly). With
    # FMM_ORDER = 1 the same field has L1 0.19 h, so the test needs order 2.
    dens, exact, R, h = _sphere(n)
    F = dd.compute_distance(dens, 0.5, h)
    err = np.abs(F.D - exact) / h
    assert 0.03 < err[R < 1].mean() <= 0.07
    assert err.max() <= 0.3


def test_shell_is_subvoxel_and_beats_fmm_initialisation():
    # The shell's closest points (tangent planes of link crossings) are exact up
    # to curvature: measured L1 0.009 h, Linf 0.02 h at n=64; scikit-fmm's own
    # interface values on the same voxels are ~5x worse.
    dens, exact, R, h = _sphere(64)
    F = dd.compute_distance(dens, 0.5, h)
    sh = F.cls > 0
    err = np.abs(F.D - exact)[sh] / h
    assert err.mean() < 0.02 and err.max() < 0.05
    ref = skfmm.distance(dens - 0.5, dx=h, order=1)
    err_fmm = np.abs(ref - exact)[sh] / h
    assert err.mean() < 0.5 * err_fmm.mean()
    # sign convention: inside positive
    assert F.D[32, 32, 32] > 0.4 and F.D[0, 0, 0] < -0.4


def test_classification_bands():
    dens, exact, R, h = _sphere(48)
    F = dd.compute_distance(dens, 0.5, h)
    d = exact / h
    snb, inb, onb = (F.cls == dd.SNB), (F.cls == dd.INB), (F.cls == dd.ONB)
    # the isosurface crosses every voxel closer than half a voxel to it ...
    assert np.all(snb[np.abs(d) < 0.5])
    # ... and only voxels within a half-diagonal (+ interpolation slack)
    assert np.abs(d[snb]).max() < np.sqrt(3) / 2 + 0.05
    # INB inside, ONB outside, just off the surface: the neighbour span
    # [min of min0, max of max0] can straddle v over two layers (measured 2.47 h)
    assert np.all(d[inb] > 0) and np.all(d[onb] < 0)
    assert np.abs(d[inb | onb]).max() < 2.6
    # every voxel within 1.5 h of the surface is in the shell
    assert np.all(F.cls[np.abs(d) < 1.5] > 0)
    # the ranges are ordered as the paper requires
    r = dd.shell_ranges(dens)
    fin1 = np.isfinite(r.min1)
    assert np.all(r.max1[fin1] <= r.min0[fin1])
    finm = np.isfinite(r.maxm1)
    assert np.all(r.max0[finm] <= r.minm1[finm])


def test_local_update_matches_full_recompute():
    dens, exact, R, h = _sphere(48)
    band = 4 * h
    F = dd.compute_distance(dens, 0.5, h, band=band)
    burnt = dens.copy()
    burnt[30:38, 20:28, 20:28] = 0.0             # material gone (a burnt pocket)
    U = dd.update_distance(F, burnt, 0.5, burnt != dens)
    G = dd.compute_distance(burnt, 0.5, h, band=band)
    # ties among equidistant link crossings at the pocket's sharp edges can pick
    # different tangent planes: 0.05 h
    assert np.abs(U.D - G.D).max() < 0.05 * h
    assert np.array_equal(U.cls, G.cls)
    assert np.abs(G.D).max() <= band + 1e-12


def test_trilinear_gradient_of_linear_field_is_exact():
    x = np.indices((5, 6, 7)).astype(float)
    D = 0.3 * x[0] - 0.2 * x[1] + 0.7 * x[2]
    pts = np.random.default_rng(0).uniform(0, 4, (50, 3))
    np.testing.assert_allclose(dd.sample(D, pts), pts @ [0.3, -0.2, 0.7], atol=1e-12)
    np.testing.assert_allclose(dd.sample_gradient(D, pts, 0.5), np.tile([0.6, -0.4, 1.4], (50, 1)),
                               atol=1e-12)
