"""Fronts on moving fuels (usdfire.surface.posed): walked on the start pose, measured on the pose.

Reference answers are closed forms: a rigid motion with no wind or slope term
changes nothing but where the front is (so the posed front is the static front
moved, to round-off); the same scene scaled by s gives the front scaled by s
(the solver's tolerances scale with the mesh); a fuel carried through still air
spreads slower ahead of its motion than behind it (head wind exp(-k_w U / U_ref)).
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from usdfire.fields.speed import SpeedModel
from usdfire.model import FuelMesh, Ignition, MeshMotion
from usdfire.surface.pipeline import simulate_fuel

FRAMES = np.arange(12) / 24.0


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _sphere(radius, motion=None):
    tm = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    v = np.asarray(tm.vertices)
    fuel = FuelMesh("/S", "S", v, np.asarray(tm.faces), np.ones(len(v)), np.ones(len(v)), 5.0)
    if motion is not None:
        times = np.arange(4 * (len(FRAMES) - 1) + 1) / (4 * 24.0)   # frames are samples
        fuel.motion = MeshMotion("transformed", times, np.stack([motion(v, t) for t in times]))
    k = int(np.argmax(v[:, 0]))                    # seed at +x
    ig = Ignition("/I", "/S", v[k][None], v[k][None], np.array([int(tm.vertex_faces[k][0])]), 0.0)
    return fuel, [ig]


def test_motion_interpolates_linearly_and_holds_outside():
    """Exact: linear in time between samples, held outside, velocity = the sample slope."""
    P = np.array([[[0.0, 0, 0]], [[1.0, 2, 0]], [[1.0, 2, 4]]])
    m = MeshMotion("deforming", np.array([0.0, 1.0, 3.0]), P)
    assert np.allclose(m.points_at(0.25), [[0.25, 0.5, 0]])
    assert np.allclose(m.points_at(2.0), [[1.0, 2, 2]])
    assert np.allclose(m.points_at(-1.0), P[0]) and np.allclose(m.points_at(9.0), P[2])
    assert np.allclose(m.velocity_at(2.0), [[0, 0, 2.0]])


@pytest.mark.parametrize("omega", [0.0, 2.0])
def test_rigid_motion_moves_the_front_and_changes_nothing_else(omega):
    """With no wind or slope term a rigid motion only places the front.

    Translation (omega = 0): the pose is linear in time, so the posed front is the
    static one moved, to round-off (1e-12 of the size). Turning at omega rad/s: between
    pose samples dt apart the linear blend of two rotations is a chord, shorter by at
    most (omega dt)^2 / 8, so the speed (and the distance s0 T walked) is off by at most
    that fraction: the tolerance.
    """
    R, T = 0.5, np.array([3.0, -1.0, 2.0])

    def move(v, t):
        return v @ _rot_z(omega * t).T + T * t

    speed = SpeedModel(base=0.4, wind_factor=0.0, slope_factor=0.0)
    static = simulate_fuel(*_sphere(R), speed, FRAMES)
    moving = simulate_fuel(*_sphere(R, move), speed, FRAMES)
    chord = (omega / 96.0) ** 2 / 8.0
    tol = max(1e-12 * R, chord * 0.4 * FRAMES[-1])
    for a, b in zip(static.fronts, moving.fronts):
        assert np.array_equal(a.counts, b.counts)
        assert np.allclose(move(a.points, a.seconds), b.points, rtol=0, atol=tol)
    if omega == 0.0:
        assert np.allclose(static.arrival_time, moving.arrival_time, rtol=1e-12, atol=0)


@pytest.mark.parametrize("scale", [1.5e-3, 1e3])
def test_front_scales_with_the_mesh(scale):
    """A 1.5 mm (or 1 km) moving fuel keeps the same front as the 1 m one, scaled: same vertex
    counts every frame, positions within 1e-6 of the size (round-off of the scaled arithmetic)."""
    def move(s):
        return lambda v, t: v @ _rot_z(1.5 * t).T + np.array([0.0, 0.7 * s, 0.0]) * t

    ref = simulate_fuel(*_sphere(0.5, move(1.0)), SpeedModel(base=0.4), FRAMES)
    # U_ref = 1 m/s is `scale` units/s in the scaled scene, as a stage's metersPerUnit makes it
    small = simulate_fuel(*_sphere(0.5 * scale, move(scale)),
                          SpeedModel(base=0.4 * scale, wind_ref=scale), FRAMES)
    assert sum(len(f.points) for f in small.fronts[-3:]) > 0      # the front is still there
    for a, b in zip(ref.fronts, small.fronts):
        assert np.array_equal(a.counts, b.counts)
        assert np.allclose(a.points * scale, b.points, atol=1e-6 * scale)


def test_carried_fuel_meets_a_head_wind():
    """A sphere carried at 1 m/s along +y in still air, seeded on its equator: the front
    climbs against the motion slower than it runs down (k_w = 1, U_ref = 1 m/s: a factor of
    up to e^2 between the two; asserted only > 1.5 so the test is about the sign and size)."""
    def carry(v, t):
        return v + np.array([0.0, 1.0, 0.0]) * t

    fuel, ig = _sphere(0.5, carry)
    res = simulate_fuel(fuel, ig, SpeedModel(base=0.4, wind_factor=1.0, slope_factor=0.0), FRAMES)
    v = fuel.points
    reached = np.isfinite(res.arrival_time)
    ahead = reached & (v[:, 1] > 0.15)
    behind = reached & (v[:, 1] < -0.15)
    # distance reached in the time, per side: the lowest/highest point reached
    up_reach = v[ahead, 1].max() if ahead.any() else 0.0
    down_reach = -v[behind, 1].min()
    assert down_reach > 1.5 * up_reach, (down_reach, up_reach)
