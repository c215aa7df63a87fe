"""Benchmark: fire-front vertex-steps per second on a ~100k-triangle mesh.

A gently bumpy 224 x 224 grid (100,352 triangles) with 5 x 5 seeds grown
until the 25 fronts hold 10k+ vertices together, then timed sub-steps
(``FrontSolver.step``: normals, speed, face walk, stamping, kill test,
resampling). Throughput = front vertices x sub-steps / second.

Run: ``.venv/bin/python -m bench.bench_surface`` (``--quick`` for a small case).
"""
from __future__ import annotations

import sys
import time

import numpy as np


def measure_triad_gbs(n: int = 64 * 1024 * 1024, repeats: int = 3) -> float:
    """Fused triad a = b + s*c over ``n`` float32 (Dr.Jit kernel), GB/s (12 bytes/element)."""
    from usdfire.backend import Float, dr
    b = dr.full(Float, 1.0, n)
    c = dr.full(Float, 2.0, n)
    dr.eval(b, c)
    best = np.inf
    for _ in range(repeats + 1):
        t = time.perf_counter()
        a = b + 3.0 * c
        dr.eval(a)
        dr.sync_thread()
        best = min(best, time.perf_counter() - t)
    return 12.0 * n / best / 1e9


def _plane(n: int):
    """n x n quad grid on the unit square, split into 2 n^2 triangles."""
    x = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    P = np.c_[X.ravel(), Y.ravel(), 0.02 * np.sin(6 * X.ravel()) * np.cos(5 * Y.ravel())]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return P, np.r_[np.c_[a, b, c], np.c_[a, c, d]]


def run(quick: bool = False) -> list[dict]:
    import resource

    from usdfire.model import FuelMesh
    from usdfire.surface.front import FrontSolver
    from usdfire.surface.pipeline import vertex_fuel_term
    from usdfire.surface.speed import SpeedModel
    from usdfire.surface.topology import build_topology

    n = 80 if quick else 224                      # 2 n^2 = 12.8k / 100.4k triangles
    k = 3 if quick else 5                         # k x k seeds, 1/k apart
    P, F = _plane(n)
    fuel = FuelMesh("/Bench", "Bench", P, F, np.ones(len(P)), np.ones(len(P)), 4.0)
    t0 = time.perf_counter()
    topo = build_topology(P, F)
    t_topo = time.perf_counter() - t0
    solver = FrontSolver(topo, vertex_fuel_term(fuel), SpeedModel(base=0.05))
    c = (np.arange(k) + 0.5) / k
    cen = topo.corners.mean(axis=1)
    for x in c:
        for y in c:
            f0 = int(np.argmin(np.linalg.norm(cen[:, :2] - [x, y], axis=1)))
            solver.t = 0.0
            solver.ignite(f0, cen[f0], 0.0)
            solver.add_seed()
    # grow the k^2 circles to 0.8 of half their spacing (no merging yet)
    t_end = 0.8 * (0.5 / k) / 0.05
    while solver.t < t_end:
        solver.step(min(solver.max_dt(), t_end - solver.t))
    steps = 20 if quick else 30
    vs0, r0 = solver.vertex_steps, solver.repairs
    solver.step(solver.max_dt())                  # warm
    vs0, r0 = solver.vertex_steps, solver.repairs
    t = time.perf_counter()
    for _ in range(steps):
        solver.step(solver.max_dt())
    dt = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    vsteps = solver.vertex_steps - vs0
    return [{
        "kernel": "surface.front_step",
        "size": f"{len(F)} tris, {k * k} fronts, {solver.n} verts",
        "throughput": vsteps / dt, "unit": "vertex-steps/s", "seconds": dt,
        "peak_mem_mb": peak, "bound_fraction": None,
        "notes": f"{steps} sub-steps (normals+speed+walk+stamp+kill+resample, numpy), "
                 f"{solver.repairs - r0} repairs; topology build {t_topo:.2f}s; peak = process RSS",
    }]


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(row)
