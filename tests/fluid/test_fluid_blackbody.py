"""Blackbody colour and the smoke → EmissiveVolume conversion (render/smoke.py)."""
import numpy as np
import pytest

from usdfire.render.smoke import (SIGMA_SB, blackbody_radiance, blackbody_rgb, blackbody_rgb_grid,
                          blackbody_xyz, cie_xyz_fit, planck, smoke_volume)
from usdfire.model import Grid


def test_total_radiance_is_stefan_boltzmann():
    # ∫ B_λ dλ = σT⁴/π exactly; the quadrature over 10 nm–1 cm misses < 1e-5 of it.
    T = np.array([500.0, 1000.0, 2000.0, 6000.0])
    np.testing.assert_allclose(blackbody_radiance(T), SIGMA_SB * T ** 4 / np.pi, rtol=1e-5)
    r = blackbody_radiance([1200.0, 2400.0])
    assert r[1] / r[0] == pytest.approx(16.0, rel=1e-5)   # doubling T: 2⁴


def test_wien_peak():
    # Wien's displacement law: λ_max T = 2.897771955e-3 m K
    lam = np.linspace(1e-7, 1e-5, 200001)
    for T in (1500.0, 3000.0):
        assert lam[np.argmax(planck(lam, T))] * T == pytest.approx(2.897771955e-3, rel=1e-4)


def test_colour_goes_red_yellow_white():
    def norm(T):
        c = blackbody_rgb(T)
        return c / c.max()
    r1000, r2000, r3500, r6500 = norm(1000.0), norm(2000.0), norm(3500.0), norm(6500.0)
    assert r1000[0] == 1 and r1000[1] < 0.1 and r1000[2] < 0.01          # deep red
    assert r2000[0] == 1 and 0.15 < r2000[1] < 0.45 and r2000[2] < 0.05  # orange
    assert r3500[0] == 1 and r3500[1] > 0.5 and r3500[2] < r3500[1]      # yellowish
    assert r6500.min() > 0.9                                             # white (sRGB white is D65)
    ts = np.linspace(1000.0, 6500.0, 40)
    c = blackbody_rgb(ts)
    assert np.all(np.diff(c[:, 1] / c[:, 0]) > 0) and np.all(np.diff(c[:, 2] / c[:, 0]) >= 0)
    y = blackbody_xyz(ts)[:, 1]
    assert np.all(np.diff(y) > 0)   # brighter when hotter


def test_planckian_locus_matches_published_chromaticities():
    # CIE 1931 chromaticities of the Planckian locus (CIE 15:2004; illuminant A = 2856 K):
    # 1000 K (0.6528, 0.3444), 2856 K (0.44757, 0.40745), 6500 K (0.3135, 0.3236).
    # With the official 1 nm CMF table the 1 nm Riemann sum is good to ~2e-4.
    def xy(T):
        v = blackbody_xyz(T)
        return v[:2] / v.sum()
    np.testing.assert_allclose(xy(1000.0), [0.6528, 0.3444], atol=5e-4)
    np.testing.assert_allclose(xy(2856.0), [0.44757, 0.40745], atol=5e-4)
    np.testing.assert_allclose(xy(6500.0), [0.3135, 0.3236], atol=5e-4)
    # the analytic fit (fallback without Mitsuba) agrees to its published accuracy
    lam = np.arange(360.0, 831.0)
    for T, tol in ((2000.0, 3e-3), (4000.0, 2e-3), (8000.0, 2e-3)):
        B = planck(lam * 1e-9, T)
        fit = (B[:, None] * cie_xyz_fit(lam)).sum(0)
        np.testing.assert_allclose(fit[:2] / fit.sum(), xy(T), atol=tol)


def test_table_lookup_matches_direct_evaluation():
    T = np.linspace(293.0, 3000.0, 1000).reshape(10, 10, 10)
    direct = blackbody_rgb(T)
    np.testing.assert_allclose(blackbody_rgb_grid(T), direct, rtol=2e-3, atol=1e-6 * direct.max())


def test_smoke_volume_placement_absorption_and_exposure():
    d = np.zeros((4, 5, 6), np.float32)
    d[1, 2, 3] = 0.5
    T = np.full(d.shape, 293.0, np.float32)
    T[1, 2, 3] = 1500.0
    origin = np.array([1.0, 2.0, 3.0])
    dg, tg = Grid(data=d, voxel_size=0.5, origin=origin), Grid(data=T, voxel_size=0.5, origin=origin)
    v0 = smoke_volume(dg, tg, exposure=0.0, extinction=4.0, albedo=0.25)
    np.testing.assert_allclose(v0.bbox_min, origin - 0.25)
    np.testing.assert_allclose(v0.bbox_max, origin - 0.25 + 0.5 * np.array(d.shape))
    assert v0.sigma_t[1, 2, 3] == pytest.approx(2.0) and v0.sigma_t.sum() == pytest.approx(2.0)
    # opaque-limit calibration: emission / σ_a at t_ref has luminance Y = 1 (exposure 0)
    rgb = v0.emission[1, 2, 3] / (2.0 * 0.75)
    from usdfire.render.smoke import XYZ_TO_SRGB
    assert (np.linalg.solve(XYZ_TO_SRGB, rgb))[1] == pytest.approx(1.0, rel=2e-2)  # clipping of b<0 only
    assert np.all(v0.emission[0] == 0)        # no smoke, ambient air: nothing
    v1 = smoke_volume(dg, tg, exposure=1.0, extinction=4.0, albedo=0.25)
    np.testing.assert_allclose(v1.emission, 2 * v0.emission, rtol=1e-6)
    with pytest.raises(ValueError, match="albedo"):
        smoke_volume(dg, tg, albedo=1.5)
    with pytest.raises(ValueError, match="voxel size"):
        smoke_volume(dg, Grid(data=T, voxel_size=0.25, origin=origin))
