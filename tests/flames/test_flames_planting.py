"""Flame roots: on the surface, in the burning region, at the requested density."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from flames_helpers import fuel_from, ignition, plane_mesh
from usdfire.flames.planting import (candle_roots, expected_births, interpolate, is_burning,
                                     plant_births, surface_points)


def _poisson_ok(n, mean, k=4.5):
    """A Poisson count lies within k standard deviations of its mean (k = 4.5:
    a correct sampler fails about once in 150 000 runs)."""
    return abs(n - mean) <= k * np.sqrt(mean)


def test_density_matches_requested_flames_per_area_with_linear_fuel_density():
    # Unit square fully burning, fuel density d = x per vertex: the intensity
    # rate*d integrates exactly to rate*duration*1/2 (linear d is reproduced by
    # barycentric interpolation).
    mesh = plane_mesh(1.0, 16)
    fuel = fuel_from(mesh, burn=100.0, density=mesh.vertices[:, 0])
    arrival = np.zeros(fuel.vertex_count)
    rate, dur = 800.0, 2.5
    mean = rate * dur * 0.5
    assert expected_births(fuel, rate, dur) == pytest.approx(mean, rel=1e-12)
    roots = plant_births(fuel, arrival, 0.0, dur, rate, np.random.default_rng(0))
    assert _poisson_ok(len(roots), mean)
    x = surface_points(fuel, roots.face, roots.bary)[:, 0]
    # the roots' x follow density 2x on [0,1]: mean 2/3, sd 1/sqrt(18); 4.5 sigma of the mean
    assert abs(x.mean() - 2 / 3) < 4.5 / np.sqrt(18 * len(x))
    assert np.all((roots.birth > 0.0) & (roots.birth <= dur))
    assert np.all(np.diff(roots.birth) >= 0)


def test_roots_lie_on_the_surface_inside_the_burning_region(sphere_fuel):
    fuel = sphere_fuel
    seed = np.array([0.0, 0.0, 0.5])
    s = 0.3
    arrival = 0.5 * np.arccos(np.clip(fuel.points @ seed / 0.25, -1, 1)) / s
    roots = plant_births(fuel, arrival, 1.0, 2.0, 3000.0, np.random.default_rng(1))
    assert len(roots) > 100
    p = surface_points(fuel, roots.face, roots.bary)
    mesh = trimesh.Trimesh(fuel.points, fuel.faces, process=False)
    _, dist, _ = trimesh.proximity.closest_point(mesh, p)
    assert np.max(dist) < 1e-9
    a = interpolate(arrival, fuel, roots.face, roots.bary)
    assert np.all(is_burning(a, roots.birth, fuel.burn_duration))
    # geometric check with the exact geodesic: interpolation of arrival on a mesh
    # with edges ~0.03 differs from the geodesic by less than one edge / s
    geo = 0.5 * np.arccos(np.clip((p / np.linalg.norm(p, axis=1)[:, None]) @ seed / 0.5, -1, 1))
    assert np.all(geo <= s * roots.birth + 0.05)
    assert np.all(geo > s * (roots.birth - fuel.burn_duration) - 0.05)


def test_no_roots_on_zero_density_burnt_out_or_non_combustible_parts():
    mesh = plane_mesh(1.0, 20)
    x = mesh.vertices[:, 0]
    dens = np.where(x < 0.5 - 1e-9, 1.0, 0.0)            # right half has no fuel
    fuel = fuel_from(mesh, burn=1.0, density=dens)
    arrival = np.where(mesh.vertices[:, 1] < 0.5 - 1e-9, 0.0, 10.0)   # top half ignites late
    roots = plant_births(fuel, arrival, 2.0, 3.0, 5000.0, np.random.default_rng(2))
    # at t in (2, 3] the bottom half (arrival 0, burn 1) is burnt out and the top
    # (arrival 10) not lit: only the row of faces straddling y = 0.5, where the
    # interpolated arrival passes through (1, 3], may burn, and only where d > 0
    p = surface_points(fuel, roots.face, roots.bary)
    assert np.all((p[:, 1] >= 0.5 - 1 / 20 - 1e-12) & (p[:, 1] <= 0.5 + 1 / 20 + 1e-12))
    a = interpolate(arrival, fuel, roots.face, roots.bary)
    assert np.all((a > 1.0) & (a <= 3.0))
    assert np.all(interpolate(dens, fuel, roots.face, roots.bary) > 0)
    assert np.all(p[:, 0] < 0.5 + 1 / 20)
    roots = plant_births(fuel, arrival, 0.0, 0.5, 5000.0, np.random.default_rng(2))
    assert len(roots) > 50
    p = surface_points(fuel, roots.face, roots.bary)
    assert np.all(p[:, 0] <= 0.5 + 1e-12) and np.all(p[:, 1] <= 0.5 + 1e-12)
    fuel.combustible = False
    assert len(plant_births(fuel, arrival, 0.0, 0.5, 5000.0, np.random.default_rng(2))) == 0


def test_same_generator_seed_same_roots(sphere_fuel):
    arrival = np.zeros(sphere_fuel.vertex_count)
    a = plant_births(sphere_fuel, arrival, 0.0, 0.1, 1000.0, np.random.default_rng(9))
    b = plant_births(sphere_fuel, arrival, 0.0, 0.1, 1000.0, np.random.default_rng(9))
    assert np.array_equal(a.face, b.face) and np.array_equal(a.bary, b.bary)


def test_candle_roots_one_per_ignition_point(sphere_fuel):
    ig = ignition(sphere_fuel, [[0.0, 0.0, 0.7], [0.6, 0.0, 0.0]], time=0.5)
    roots, owner = candle_roots(sphere_fuel, [ig])
    assert len(roots) == 2 and np.all(roots.birth == 0.5) and np.all(owner == 0)
    assert np.allclose(surface_points(sphere_fuel, roots.face, roots.bary), ig.surface_points, atol=1e-12)


def test_bad_arrival_field_names_the_prim(sphere_fuel):
    with pytest.raises(ValueError, match="/World/Sphere"):
        plant_births(sphere_fuel, np.zeros(3), 0.0, 1.0, 1.0, np.random.default_rng(0))


def test_extend_arrival_fills_the_unreached_rim_only():
    """Unreached neighbours of reached vertices get a_u + d/s, never before t_end; the rest stay inf."""
    from usdfire.model import FuelMesh
    from usdfire.flames.planting import extend_arrival

    pts = np.array([[0, 0, 0], [2.0, 0, 0], [0, 0.5, 0], [4.0, 0.5, 0]])
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    fuel = FuelMesh(path="/F", name="F", points=pts, faces=faces, density=np.ones(4), oxygen=np.ones(4),
                    burn_duration=1.0)
    arrival = np.array([0.0, np.inf, np.inf, np.inf])
    out = extend_arrival(fuel, arrival, t_end=1.0, speed=1.0)
    assert out[0] == 0.0
    assert out[1] == pytest.approx(2.0)        # 0 + 2 / 1
    assert out[2] == pytest.approx(1.0)        # 0 + 0.5 / 1 = 0.5, but not reached by t_end = 1
    assert np.isinf(out[3])                    # not next to a reached vertex
    assert np.array_equal(extend_arrival(fuel, arrival, 1.0, 0.0), arrival)   # no spread: unchanged
