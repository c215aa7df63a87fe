"""Benchmark: fire-front vertex-steps per second on a ~100k-triangle mesh.

A UV sphere with ~100k faces, 40 seeds grown until the fronts hold 10k+
vertices together, then timed sub-steps
(``FrontSolver.step``: normals, speed, face walk, stamping, kill test,
resampling). Throughput = front vertices x sub-steps / second.

Run: ``.venv/bin/python -m bench.bench_surface`` (``--quick`` for a small case).
"""
from __future__ import annotations

import sys
import time
import tracemalloc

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


def _mesh(n_lat: int, n_lon: int):
    import trimesh
    m = trimesh.creation.uv_sphere(radius=1.0, count=[n_lat, n_lon])
    return np.asarray(m.vertices), np.asarray(m.faces)


def run(quick: bool = False) -> list[dict]:
    from usdfire.model import FuelMesh
    from usdfire.surface.front import FrontSolver
    from usdfire.surface.pipeline import vertex_fuel_term
    from usdfire.surface.speed import SpeedModel
    from usdfire.surface.topology import build_topology

    n_lat, n_lon = (64, 64) if quick else (224, 224)
    target = 1500 if quick else 10000
    P, F = _mesh(n_lat, n_lon)
    fuel = FuelMesh("/Bench", "Bench", P, F, np.ones(len(P)), np.ones(len(P)), 4.0)
    t0 = time.perf_counter()
    topo = build_topology(P, F)
    t_topo = time.perf_counter() - t0
    solver = FrontSolver(topo, vertex_fuel_term(fuel), SpeedModel(base=0.05))
    # many seeds (a front of one fire on this mesh holds ~2k vertices at most),
    # grown until the fronts hold ``target`` vertices together
    rng = np.random.default_rng(0)
    n_seeds = 8 if quick else 40
    fs = rng.choice(np.nonzero(~topo.degenerate)[0], n_seeds, replace=False)
    for f0 in fs:
        solver.t = 0.0
        solver.ignite(int(f0), topo.corners[f0].mean(0), 0.0)
        solver.add_seed()
    while solver.n < target:
        solver.step(solver.max_dt())
    steps = 20 if quick else 30
    tracemalloc.start()
    vs0 = solver.vertex_steps
    t = time.perf_counter()
    for _ in range(steps):
        solver.step(solver.max_dt())
    dt = time.perf_counter() - t
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    vsteps = solver.vertex_steps - vs0
    rows = [{
        "kernel": "surface.front_step",
        "size": f"{len(F)} tris, front {solver.n} verts",
        "throughput": vsteps / dt, "unit": "vertex-steps/s", "seconds": dt,
        "peak_mem_mb": peak / 2 ** 20, "bound_fraction": None,
        "notes": f"{steps} sub-steps (walk+stamp+kill+resample, numpy), {solver.repairs} repairs total; "
                 f"topology build {t_topo:.2f}s",
    }]
    return rows


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(row)
