"""Fire fronts on meshes against docs/validation.md (closed forms, independent geodesics).

Tolerances are in units of the mesh edge length h: the front is a polyline whose
vertices sit on the (piecewise-flat) mesh, stamped arrival times are planar
extrapolations inside one face, so errors of a fraction of h are the scheme's
resolution; each test says which fraction and why.
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tests.surface.meshes import fuel_of, grid_plane, ignition_on
from usdfire.surface.pipeline import simulate_fuel
from usdfire.fields.speed import SpeedModel


def _polygon_area_perimeter(pts: np.ndarray):
    q = np.roll(pts, -1, axis=0)
    area = 0.5 * abs(np.sum(pts[:, 0] * q[:, 1] - q[:, 0] * pts[:, 1]))
    return area, np.linalg.norm(q - pts, axis=1).sum()


def _split(fr):
    return np.split(fr.points, np.cumsum(fr.counts)[:-1]) if len(fr.counts) else []


def test_plane_circle_radius_and_area():
    n, size, s = 60, 2.0, 0.05
    h = size / n
    P, F = grid_plane(n, size, jitter=0.3)
    seed = np.array([0.013, -0.021, 0.0])
    res = simulate_fuel(fuel_of(P, F), [ignition_on(P, F, seed)], SpeedModel(base=s),
                        np.arange(0.0, 16.0, 3.0))
    for fr in res.fronts[1:]:
        assert len(fr.counts) == 1
        pts = fr.points
        r = np.linalg.norm(pts[:, :2] - seed[:2], axis=1)
        R = s * fr.seconds
        # vertices lie on the circle: radius within 0.05 h (start-up circle + walk)
        assert abs(r.mean() - R) < 0.05 * h, (fr.seconds, r.mean(), R)
        assert r.std() < 0.05 * h
        # inscribed N-gon: area short of pi R^2 by 1 - (N/2pi) sin(2pi/N), plus the
        # radius tolerance (2 * 0.05 h / R relative)
        N = len(pts)
        area, _ = _polygon_area_perimeter(pts[:, :2])
        deficit = 1 - N / (2 * np.pi) * np.sin(2 * np.pi / N)
        rel = area / (np.pi * R ** 2)
        assert 1 - deficit - 0.1 * h / R <= rel <= 1 + 0.1 * h / R, (N, rel, deficit)
    # arrival time = distance / s at every reached vertex, within 0.5 h / s
    d = np.linalg.norm(P[:, :2] - seed[:2], axis=1)
    a = res.arrival_time
    reached = np.isfinite(a)
    assert np.all(reached == (d < s * 15.0 - 0.5 * h) | reached)
    assert np.all(reached[d < s * 15.0 - h])
    assert not np.any(reached[d > s * 15.0 + h])
    assert np.max(np.abs(a[reached] - d[reached] / s)) < 0.5 * h / s


def _sphere_run(subdiv=4, R=1.0, s=0.1, frames=22):
    m = trimesh.creation.icosphere(subdiv, radius=R)
    P, F = np.asarray(m.vertices), np.asarray(m.faces)
    seed = np.array([0.0, 0.0, R])
    T = np.pi * R / s
    res = simulate_fuel(fuel_of(P, F), [ignition_on(P, F, seed)], SpeedModel(base=s),
                        np.linspace(0, 1.05 * T, frames))
    return P, F, seed, res, T


def test_sphere_geodesic_circle_and_antipode():
    R, s = 1.0, 0.1
    P, F, seed, res, T = _sphere_run(R=R, s=s)
    h = float(np.mean(trimesh.Trimesh(P, F).edges_unique_length))
    for fr in res.fronts[1:-2]:
        loops = _split(fr)
        assert len(loops) == 1, (fr.seconds, fr.counts)
        pts = loops[0]
        per = np.linalg.norm(np.roll(pts, -1, 0) - pts, axis=1).sum()
        exact = 2 * np.pi * R * np.sin(s * fr.seconds / R)
        # chords of an inscribed polygon on a polyhedral sphere: within 2% + 0.2 h
        assert abs(per - exact) < 0.02 * exact + 0.2 * h, (fr.seconds, per, exact)
        # every vertex at geodesic distance s t (great circle on the sphere), 0.3 h
        ang = np.arccos(np.clip(pts @ seed / (np.linalg.norm(pts, axis=1) * R), -1, 1))
        assert np.max(np.abs(ang * R - s * fr.seconds)) < 0.3 * h
    # closed at the antipode shortly after pi R / s (within one edge of travel)
    after = [fr for fr in res.fronts if fr.seconds > T + h / s]
    assert after and all(len(fr.counts) == 0 for fr in after)
    a = res.arrival_time
    assert np.all(np.isfinite(a))
    # arrival vs exact great-circle distance / s: polyhedral geodesics are shorter
    # by O(h^2/R), the stamping is first order in h: 0.5 h / s
    gc = R * np.arccos(np.clip(P @ seed / R ** 2, -1, 1))
    assert np.max(np.abs(a - gc / s)) < 0.5 * h / s


def test_arrival_matches_heat_method_geodesic_on_bumpy_mesh():
    pp3d = pytest.importorskip("potpourri3d")
    n, size, s = 50, 2.0, 0.05
    P, F = grid_plane(n, size, jitter=0.2,
                      height=lambda x, y: 0.25 * np.sin(2.5 * x) * np.cos(2.0 * y))
    seed_v = int(np.argmin(np.linalg.norm(P[:, :2] - [-0.3, 0.1], axis=1)))
    seed = P[seed_v]
    res = simulate_fuel(fuel_of(P, F), [ignition_on(P, F, seed)], SpeedModel(base=s),
                        np.arange(0.0, 20.0, 2.0))
    d = pp3d.MeshHeatMethodDistanceSolver(P, F).compute_distance(seed_v)
    h = float(np.mean(trimesh.Trimesh(P, F).edges_unique_length))
    a = res.arrival_time
    m = np.isfinite(a) & (d < s * 19.0 - h)
    assert m.sum() > 500
    assert np.all(np.isfinite(a[d < s * 19.0 - 2 * h]))
    err = a[m] - d[m] / s
    # heat-method distance is itself O(h) accurate: mean |err| < 0.3 h/s, max < 1.5 h/s
    assert np.mean(np.abs(err)) < 0.3 * h / s, np.mean(np.abs(err)) * s / h
    assert np.max(np.abs(err)) < 1.5 * h / s, np.max(np.abs(err)) * s / h


def test_two_seeds_merge_into_one_curve():
    n, size, s = 50, 2.0, 0.05
    h = size / n
    P, F = grid_plane(n, size, jitter=0.25)
    seeds = np.array([[-0.2, 0.0, 0.0], [0.2, 0.05, 0.0]])
    res = simulate_fuel(fuel_of(P, F), [ignition_on(P, F, seeds)], SpeedModel(base=s),
                        np.array([0.0, 2.0, 8.0, 12.0]))
    assert len(res.fronts[1].counts) == 2                # r = 0.1: apart
    for fr in res.fronts[2:]:                            # r = 0.4, 0.6: merged
        assert len(fr.counts) == 1, fr.counts
        pts = fr.points
        dmin = np.min(np.linalg.norm(pts[:, None, :2] - seeds[None, :, :2], axis=2), axis=1)
        # the merged curve is the union boundary: distance to the nearer seed = s t
        assert np.max(np.abs(dmin - s * fr.seconds)) < 0.5 * h
    d = np.min(np.linalg.norm(P[:, None, :2] - seeds[None, :, :2], axis=2), axis=1)
    a = res.arrival_time
    m = np.isfinite(a)
    assert np.max(np.abs(a[m] - d[m] / s)) < 0.75 * h / s


def _extent(fr, seed, u):
    return float(np.max((fr.points - seed) @ u))


def test_slope_uphill_faster_by_formula():
    # plane tilted 30 degrees about x, gravity -z: uphill is +y'
    n, size, s, k = 50, 2.0, 0.05, 1.0
    th = np.deg2rad(30.0)
    P, F = grid_plane(n, size)
    P = np.c_[P[:, 0], P[:, 1] * np.cos(th), P[:, 1] * np.sin(th)]
    seed = np.array([0.0, 0.0, 0.0])
    up_dir = np.array([0.0, np.cos(th), np.sin(th)])
    sm = SpeedModel(base=s, slope_factor=k, up=np.array([0.0, 0.0, 1.0]))
    t = 8.0
    res = simulate_fuel(fuel_of(P, F), [ignition_on(P, F, seed)], sm, np.array([0.0, t]))
    fr = res.fronts[-1]
    up, down = _extent(fr, seed, up_dir), _extent(fr, seed, -up_dir)
    side = _extent(fr, seed, np.array([1.0, 0, 0]))
    # Huygens: the extreme point in direction u advances at s(u) = s0 exp(k u.up)
    h = size / n
    assert up > down
    assert abs(up - s * t * np.exp(k * np.sin(th))) < 0.05 * s * t * np.exp(k * np.sin(th)) + 0.3 * h
    assert abs(down - s * t * np.exp(-k * np.sin(th))) < 0.05 * s * t + 0.3 * h
    assert abs(side - s * t) < 0.05 * s * t + 0.3 * h


def test_wind_downwind_faster_by_formula():
    n, size, s, kw = 50, 2.0, 0.05, 1.0
    P, F = grid_plane(n, size, jitter=0.2)
    seed = np.array([0.0, 0.0, 0.0])
    w = np.array([0.6, 0.0, 0.0])                         # 0.6 m/s along +x, U_ref = 1 m/s
    sm = SpeedModel(base=s, wind_factor=kw, wind_ref=1.0,
                    wind=lambda x, t: np.broadcast_to(w, x.shape))
    t = 8.0
    res = simulate_fuel(fuel_of(P, F), [ignition_on(P, F, seed)], sm, np.array([0.0, t]))
    fr = res.fronts[-1]
    h = size / n
    dn, upw = _extent(fr, seed, np.array([1.0, 0, 0])), _extent(fr, seed, np.array([-1.0, 0, 0]))
    assert dn > upw
    assert abs(dn - s * t * np.exp(kw * 0.6)) < 0.05 * s * t * np.exp(kw * 0.6) + 0.3 * h
    assert abs(upw - s * t * np.exp(-kw * 0.6)) < 0.05 * s * t + 0.3 * h


def test_zero_fuel_strip_blocks_the_front():
    n, size, s = 50, 2.0, 0.05
    P, F = grid_plane(n, size)
    dens = np.where(np.abs(P[:, 0] - 0.3) < 0.07, 0.0, 1.0)
    res = simulate_fuel(fuel_of(P, F, density=dens), [ignition_on(P, F, [-0.3, 0.0, 0.0])],
                        SpeedModel(base=s), np.arange(0.0, 60.0, 10.0))
    a = res.arrival_time
    assert np.all(~np.isfinite(a[P[:, 0] > 0.25]))        # strip and beyond: never reached
    assert np.all(np.isfinite(a[P[:, 0] < 0.2]))         # the whole near side burnt
    for fr in res.fronts:
        if len(fr.counts):
            assert fr.points[:, 0].max() < 0.3


def test_combustible_false_never_ignites():
    P, F = grid_plane(10, 1.0)
    fuel = fuel_of(P, F)
    fuel.combustible = False
    res = simulate_fuel(fuel, [ignition_on(P, F, [0, 0, 0])], SpeedModel(base=0.05),
                        np.arange(0.0, 5.0))
    assert np.all(~np.isfinite(res.arrival_time))
    assert all(len(fr.counts) == 0 for fr in res.fronts)
