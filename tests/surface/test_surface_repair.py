"""Topology repair of the front: only where fronts really meet, and local.

* separate fronts that have not met yet never lose a vertex (no repair): a
  vertex is only declared dead inside ground that burnt clearly earlier;
* the local repair (isoline marched over a band of faces around the touched
  polylines) gives the same fronts and arrival times as re-extracting the
  isoline over the whole mesh.
"""
from __future__ import annotations

import numpy as np
import pytest

import usdfire.surface.front as front_mod
from tests.surface.meshes import fuel_of, grid_plane, ignition_on
from usdfire.surface.front import FrontSolver
from usdfire.surface.pipeline import simulate_fuel, vertex_fuel_term
from usdfire.fields.speed import SpeedModel
from usdfire.surface.topology import build_topology


def _bumpy_seeds(n, k, jitter):
    P, F = grid_plane(n, 1.0, jitter=jitter,
                      height=lambda x, y: 0.02 * np.sin(6 * x) * np.cos(5 * y))
    topo = build_topology(P, F)
    solver = FrontSolver(topo, vertex_fuel_term(fuel_of(P, F)), SpeedModel(base=0.05))
    cen = topo.corners.mean(axis=1)
    c = (np.arange(k) + 0.5) / k - 0.5
    for x in c:
        for y in c:
            f0 = int(np.argmin(np.linalg.norm(cen[:, :2] - [x, y], axis=1)))
            solver.t = 0.0
            solver.add_seed(solver.prepare_seed(f0, cen[f0], 0.0))
    return topo, solver


@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_no_repair_before_fronts_meet(jitter):
    k = 3
    topo, solver = _bumpy_seeds(60, k, jitter)
    # grow until the gap between neighbouring circles is ~2 edge lengths
    s = 0.05
    t_end = (0.5 / k - 1.5 * topo.h_median) / s
    while solver.t < t_end:
        solver.step(min(solver.max_dt(), t_end - solver.t))
    assert solver.loop.max() + 1 == k * k
    assert solver.repairs == 0


def test_local_repair_matches_whole_mesh(monkeypatch):
    n, size, s = 50, 2.0, 0.05
    P, F = grid_plane(n, size, jitter=0.25)
    seeds = np.array([[-0.2, 0.0, 0.0], [0.2, 0.05, 0.0], [0.0, 0.45, 0.0]])
    frames = np.array([0.0, 2.0, 5.0, 8.0, 12.0])

    def run():
        return simulate_fuel(fuel_of(P, F), [ignition_on(P, F, seeds)], SpeedModel(base=s),
                             frames)
    local = run()
    monkeypatch.setattr(front_mod, "LOCAL_REPAIR_RINGS", 0)
    whole = run()
    for a, b in zip(local.fronts, whole.fronts):
        assert list(a.counts) == list(b.counts)
        np.testing.assert_allclose(a.points, b.points, atol=1e-12)
    np.testing.assert_array_equal(np.isfinite(local.arrival_time), np.isfinite(whole.arrival_time))
    m = np.isfinite(local.arrival_time)
    np.testing.assert_allclose(local.arrival_time[m], whole.arrival_time[m], atol=1e-9)
