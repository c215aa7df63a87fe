"""The face walk as a Dr.Jit kernel (usdfire.surface.front_kernels) against the numpy reference.

* the walk alone, on a sphere (closed, every crossing) and a bumpy plane with open
  borders (BORDER stops), several edges per walk: same faces and statuses, positions
  and directions within 1e-12 (float64, the same operations in another order);
* whole front steps with the kernel used for every walk vs the numpy walk only, on a
  sphere, a bumpy plane and two merging fronts (repairs included): the same number of
  vertices and loops, vertices within 1e-9 and arrival times within 1e-9 s (round-off
  of the walk, carried by a few dozen steps; a topological decision taken differently
  would show as a different vertex count).
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

import usdfire.surface.front_kernels as fk
from tests.surface.meshes import grid_plane, seeded_solver
from usdfire.fields.speed import SpeedModel
from usdfire.surface import walk as ref
from usdfire.surface.front import FrontSolver
from usdfire.surface.topology import build_topology


def _sphere():
    m = trimesh.creation.icosphere(subdivisions=3)
    return np.asarray(m.vertices, float), np.asarray(m.faces)


def _bumpy():
    return grid_plane(40, 2.0, jitter=0.25, height=lambda x, y: 0.05 * np.sin(4 * x) * np.cos(3 * y))


@pytest.mark.parametrize("mesh", [_sphere, _bumpy])
def test_walk_kernel_equals_numpy(mesh):
    P, F = mesh()
    topo = build_topology(P, F)
    rng = np.random.default_rng(1)
    n = 3000
    face = rng.integers(0, len(F), n)
    pos = np.einsum("ni,nij->nj", rng.dirichlet([1, 1, 1], n), topo.corners[face])
    d = ref.project_to_face(topo, face, rng.normal(size=(n, 3)))
    dist = rng.uniform(0.0, 6.0, n) * topo.h_median          # up to ~6 edges, many crossings
    a = ref.walk(topo, face, pos, d, dist)
    b = fk.walk_kernel(topo)(face, pos, d, dist)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[3], b[3])
    for x, y in ((a[1], b[1]), (a[2], b[2]), (a[4], b[4])):
        assert np.abs(x - y).max() <= 1e-12
    if mesh is _bumpy:
        assert (a[3] == ref.BORDER).any()                       # the borders were reached


def _run(P, F, seeds, steps, min_points, monkeypatch):
    monkeypatch.setattr(fk, "MIN_POINTS", min_points)
    s = seeded_solver(FrontSolver, P, F, seeds, SpeedModel(base=0.05))
    for _ in range(steps):
        s.step(s.max_dt())
    return s


@pytest.mark.parametrize("case", ["sphere", "bumpy", "merging"])
def test_front_steps_with_the_kernel_equal_numpy(case, monkeypatch):
    if case == "sphere":
        (P, F), seeds, steps = _sphere(), [np.array([0.0, 0.0, 1.0])], 40
    elif case == "bumpy":
        (P, F), seeds, steps = _bumpy(), [np.array([0.3, -0.2, 0.0])], 40
    else:   # two fronts that meet and merge within the steps
        (P, F), seeds, steps = grid_plane(40, 2.0, jitter=0.2), [np.array([-0.15, 0.0, 0.0]),
                                                                 np.array([0.15, 0.0, 0.0])], 60
    a = _run(P, F, seeds, steps, 10 ** 9, monkeypatch)        # numpy walk only
    b = _run(P, F, seeds, steps, 0, monkeypatch)              # the kernel for every walk
    assert a.n == b.n and a.loop.max() == b.loop.max() and a.repairs == b.repairs
    assert np.abs(a.pos - b.pos).max() <= 1e-9
    fin = np.isfinite(a.arrival)
    assert np.array_equal(fin, np.isfinite(b.arrival))
    assert np.abs(a.arrival[fin] - b.arrival[fin]).max() <= 1e-9
    if case == "merging":
        assert a.repairs > 0                                   # the fronts did merge
