"""Test meshes for the surface solver (trimesh-built, plain arrays)."""
from __future__ import annotations

import numpy as np
import trimesh

from usdfire.model import FuelMesh, Ignition


def grid_plane(n: int = 40, size: float = 2.0, jitter: float = 0.0, seed: int = 0,
               height=None):
    """(points, faces) of an n x n quad grid split into triangles on [-size/2, size/2]^2.

    ``jitter`` moves interior vertices by up to that fraction of a cell (irregular
    triangles); ``height(x, y)`` gives z (default flat).
    """
    x = np.linspace(-size / 2, size / 2, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    P = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]
    if jitter:
        rng = np.random.default_rng(seed)
        inner = (np.abs(P[:, 0]) < size / 2 - 1e-9) & (np.abs(P[:, 1]) < size / 2 - 1e-9)
        P[inner, :2] += rng.uniform(-jitter, jitter, (inner.sum(), 2)) * (size / n)
    if height is not None:
        P[:, 2] = height(P[:, 0], P[:, 1])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    return P, F


def fuel_of(P, F, path="/World/Fuel", density=None, oxygen=None, burn=4.0):
    V = len(P)
    return FuelMesh(path=path, name=path.rsplit("/", 1)[-1], points=np.asarray(P, float),
                    faces=np.asarray(F, np.int64),
                    density=np.ones(V) if density is None else np.asarray(density, float),
                    oxygen=np.ones(V) if oxygen is None else np.asarray(oxygen, float),
                    burn_duration=burn)


def ignition_on(P, F, seeds, target="/World/Fuel", time=0.0, path="/World/Ignite"):
    """Project ``seeds`` onto the mesh (trimesh closest point) like stage/read does."""
    m = trimesh.Trimesh(P, F, process=False)
    seeds = np.atleast_2d(np.asarray(seeds, float))
    cp, _, fid = trimesh.proximity.closest_point(m, seeds)
    return Ignition(path=path, target=target, points=seeds, surface_points=cp,
                    faces=np.asarray(fid, np.int64), time=time)


def seeded_solver(cls, P, F, seeds, speed, density=None):
    """A front solver of class ``cls`` on (P, F) with a seed circle at the face nearest
    each point of ``seeds``, all ignited at t = 0 (``speed`` a SpeedModel)."""
    from usdfire.surface.pipeline import vertex_fuel_term
    from usdfire.surface.topology import build_topology
    topo = build_topology(P, F)
    solver = cls(topo, vertex_fuel_term(fuel_of(P, F, density=density)), speed)
    cen = topo.corners.mean(axis=1)
    for p in seeds:
        f0 = int(np.argmin(np.linalg.norm(cen - p, axis=1)))
        solver.t = 0.0
        solver.add_seed(solver.prepare_seed(f0, cen[f0], 0.0))
    return solver
