"""Flames stay out of the closed fuel they burn on (signed distance collider)."""
from __future__ import annotations

import numpy as np
import trimesh

from flames_helpers import fuel_from, inputs, plane_mesh, wind
from usdfire.flames.collide import build_collider
from usdfire.flames.kernels import skeletons_dr
from usdfire.flames.skeleton import build_skeletons
from usdfire.fields.wind import flame_wind, up_direction

R = 0.5


def _ball():
    return fuel_from(trimesh.creation.icosphere(subdivisions=3, radius=R))


def _underside_roots(n=200, seed=1):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    d[:, 2] = -np.abs(d[:, 2])
    return R * d / np.linalg.norm(d, axis=1, keepdims=True)


def test_signed_distance_of_the_ball():
    col = build_collider([_ball()])
    x = np.random.default_rng(0).uniform(-0.7, 0.7, (3000, 3))
    phi, grad, on = col.sample(x)
    r = np.linalg.norm(x, axis=1)
    near = on & (np.abs(r - R) < 0.1)
    # measured: mean |phi - (r - R)| 0.12 h, max 1.3 h within 0.1 of the surface
    err = np.abs(phi[near] - (r[near] - R)) / col.h
    assert err.mean() < 0.25 and err.max() < 2.0
    # the gradient is the outward normal
    cos = np.sum(grad[near] * x[near], axis=1) / (np.linalg.norm(grad[near], axis=1) * r[near])
    assert np.median(cos) > 0.99


def test_underside_flames_creep_round_the_ball_instead_of_through_it():
    # buoyant still air: every segment points up; flames rooted on the lower
    # half would cross the ball (down to r = 0.2 without the collider)
    col = build_collider([_ball()])
    inp = inputs([], up="Z")
    up = up_direction(inp.gravity)
    roots = _underside_roots()
    lengths = np.full(len(roots), 0.3)

    def still(x, t):
        return flame_wind(inp, x, t, 1.4)

    free = build_skeletons(roots, lengths, 8, still, 0.0, up)
    held = build_skeletons(roots, lengths, 8, still, 0.0, up, col)
    assert np.linalg.norm(free[:, 1:], axis=2).min() < 0.3
    r = np.linalg.norm(held[:, 1:], axis=2)
    # deepest particle 0.67 h inside (the grid's own error is up to 0.45 h), and
    # every segment keeps its length l/n
    assert r.min() > R - 0.75 * col.h
    np.testing.assert_allclose(np.linalg.norm(np.diff(held, axis=1), axis=2), 0.3 / 8, atol=1e-12)
    # and they still rise round the ball: measured 99 % of tips above their
    # roots, median rise 0.27 of 0.3. The exceptions sit at the south pole,
    # where the upward step is antiparallel to the normal and the push-out
    # leaves nothing of it.
    rise = held[:, -1, 2] - roots[:, 2]
    assert np.mean(rise > 0) > 0.95 and np.median(rise) > 0.2


def test_drjit_kernel_collides_like_the_numpy_reference():
    col = build_collider([_ball()])
    inp = inputs([], winds=[wind("turbulence", speed=0.4, frequency=2.0, seed=2)], up="Z")
    up = up_direction(inp.gravity)
    roots = _underside_roots(500, seed=4)
    lengths = np.random.default_rng(5).uniform(0.05, 0.4, len(roots))
    ref = build_skeletons(roots, lengths, 8, lambda x, t: flame_wind(inp, x, t, 1.2), 0.3, up, col)
    got = skeletons_dr(inp, roots, lengths, 8, 0.3, 1.2, up, col)
    assert np.max(np.abs(got - ref)) < 1e-10
    # the collider changes the result (it is not a no-op)
    assert np.max(np.abs(skeletons_dr(inp, roots, lengths, 8, 0.3, 1.2, up) - got)) > 0.05


def test_open_meshes_have_no_collider():
    assert build_collider([fuel_from(plane_mesh())]) is None
    assert build_collider([]) is None
