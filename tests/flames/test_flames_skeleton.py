"""Skeleton shape in known winds: straight lines, exact lengths, vortex handedness."""
from __future__ import annotations

import numpy as np
import pytest

from flames_helpers import inputs, wind
from usdfire.flames.skeleton import build_skeletons, drift, taper_widths
from usdfire.fields.wind import flame_wind, up_direction


def _segments(sk):
    return np.linalg.norm(np.diff(sk, axis=1), axis=2)


def test_still_air_skeletons_rise_straight_against_gravity_with_exact_length():
    inp = inputs([], up="Y")
    up = up_direction(inp.gravity)
    roots = np.random.default_rng(0).normal(size=(50, 3))
    lengths = np.linspace(0.0, 0.3, 50)
    sk = build_skeletons(roots, lengths, 8, lambda x, t: flame_wind(inp, x, t, 1.2), 0.0, up)
    assert sk.shape == (50, 9, 3)
    assert np.allclose(sk[:, 0], roots)
    assert np.allclose(sk[:, -1] - roots, lengths[:, None] * [0.0, 1.0, 0.0], atol=1e-14)
    assert np.allclose(_segments(sk), lengths[:, None] / 8, atol=1e-14)


def test_uniform_wind_leans_every_skeleton_downwind_at_atan_w_over_b():
    # V = w x_hat + b up is constant, so the skeleton is a straight segment of
    # length l at angle atan(w/b) from the vertical (exact up to round-off).
    w, b = 0.8, 1.4
    inp = inputs([], winds=[wind("uniform", (1, 0, 0), speed=w)], up="Z")
    roots = np.random.default_rng(1).uniform(-1, 1, (40, 3))
    sk = build_skeletons(roots, np.full(40, 0.2), 6, lambda x, t: flame_wind(inp, x, t, b), 0.0,
                         up_direction(inp.gravity))
    d = sk[:, -1] - sk[:, 0]
    assert np.all(d[:, 0] > 0) and np.all(d[:, 2] > 0)
    assert np.allclose(np.arctan2(d[:, 0], d[:, 2]), np.arctan2(w, b), atol=1e-12)
    assert np.allclose(np.linalg.norm(d, axis=1), 0.2, atol=1e-12)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_vortex_curls_right_handed_about_its_axis(sign):
    # No buoyancy, vortex about +-z through the origin with core radius 2: the
    # chain from (1,0,0) follows the circle r = 1 counter-clockwise seen from
    # the tip of the axis (right-hand rule). Each step of length h turns by
    # atan(h/r) and moves perpendicular to the radius, so r_i^2 = r_{i-1}^2 + h^2.
    inp = inputs([], winds=[wind("vortex", (0, 0, sign), speed=1.0, radius=2.0)], up="Z")
    n, l = 16, 1.6
    sk = build_skeletons(np.array([[1.0, 0.0, 0.3]]), np.array([l]), n,
                         lambda x, t: flame_wind(inp, x, t, 0.0), 0.0, np.array([0.0, 0.0, 1.0]))[0]
    ang = np.unwrap(np.arctan2(sk[:, 1], sk[:, 0]))
    assert np.all(sign * np.diff(ang) > 0)
    h = l / n
    r = np.hypot(sk[:, 0], sk[:, 1])
    r_exact = np.sqrt(1 + h * h * np.arange(n + 1))
    assert np.allclose(r, r_exact, rtol=1e-12)
    assert np.allclose(sk[:, 2], 0.3)
    expected_turn = np.sum(np.arctan(h / r_exact[:-1]))
    assert sign * (ang[-1] - ang[0]) == pytest.approx(expected_turn, rel=1e-12)


def test_widths_taper_from_root_to_tip():
    w = taper_widths(np.array([0.2, 0.4]), 4).reshape(2, 5)
    assert np.allclose(w[:, 0], [0.05, 0.1]) and np.all(w[:, -1] == 0) and np.all(np.diff(w, axis=1) < 0)


def test_drift_moves_a_base_by_dt_times_the_wind():
    inp = inputs([], winds=[wind("uniform", (0, 1, 0), speed=0.5)], up="Z")
    base = np.zeros((3, 3))
    out = drift(base, lambda x, t: flame_wind(inp, x, t, 1.0), 0.0, np.array([0.1, 0.2, 0.0]))
    assert np.allclose(out, [[0, 0.05, 0.1], [0, 0.1, 0.2], [0, 0, 0]])


def test_drjit_kernel_equals_numpy_reference_for_every_wind_type():
    # Same formulas in float64 lanes: agreement to round-off (1e-12 absolute on
    # skeletons of length ~0.2 after 8 steps; cos implementations differ by ulps).
    from usdfire.flames.kernels import skeletons_dr

    rng = np.random.default_rng(7)
    g = rng.normal(size=(8, 7, 6, 3))
    m = np.eye(4)
    m[:3, :3] *= 0.3
    m[:3, 3] = -1.0
    winds = [wind("uniform", (1, 0, 0), 0.5), wind("vortex", (0, 1, 1), 0.3, radius=2.0),
             wind("turbulence", speed=0.4, frequency=2.0, radius=3.0, seed=2),
             wind("radial", speed=0.1, origin=(0.2, 0, 0)),
             wind("field", speed=0.7, grid=g, grid_index_to_world=m)]
    inp = inputs([], winds=winds, up="Y")
    up = up_direction(inp.gravity)
    roots = rng.uniform(-1.5, 1.5, (3000, 3))
    lengths = rng.uniform(0, 0.3, 3000)
    for t in (0.0, 0.7):
        ref = build_skeletons(roots, lengths, 8, lambda x, tt: flame_wind(inp, x, tt, 1.1), t, up)
        assert np.max(np.abs(skeletons_dr(inp, roots, lengths, 8, t, 1.1, up) - ref)) < 1e-12
    assert skeletons_dr(inp, roots[:0], lengths[:0], 8, 0.0, 1.1, up).shape == (0, 9, 3)
