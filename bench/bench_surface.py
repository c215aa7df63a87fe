"""Benchmark: fire-front vertex-steps per second on a ~100k-triangle mesh.

A gently bumpy 224 x 224 grid (100,352 triangles), two cases:

* ``surface.front_step`` -- 7 x 7 seeds grown to 0.714 of half their spacing
  (radius ~10 edge lengths), so the 49 fronts hold 10k+ vertices together; then
  10 timed sub-steps (``FrontSolver.step``: normals, speed, face walk, stamping,
  kill test, resampling) that end ~2 edge lengths before neighbouring fronts meet
  (so no repair is expected: the row reports how many happened). The 10 steps are
  timed 3 times from the same snapshot of the solver state; the median counts.
* ``surface.front_step_merging`` -- 5 x 5 seeds grown to 0.8 of half their spacing,
  then 30 timed sub-steps through the merging of neighbouring fronts (repairs of
  the front topology included; the row reports them).

Throughput = front vertices x sub-steps / second. Front spacing is the solver's
default (tied to the local edge length).

Run: ``.venv/bin/python -m bench.bench_surface`` (``--quick`` for a small case).
"""
from __future__ import annotations

import sys
import time

import numpy as np

_STATE = ("pos", "face", "dirv", "pinned", "loop", "arrival", "t", "t_floor",
          "vertex_steps", "repairs", "full_repairs")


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


def _snapshot(solver) -> dict:
    return {k: (v.copy() if isinstance(v, np.ndarray) else v)
            for k, v in ((k, getattr(solver, k)) for k in _STATE)}


def _restore(solver, snap: dict) -> None:
    for k, v in snap.items():
        setattr(solver, k, v.copy() if isinstance(v, np.ndarray) else v)
    solver._ns_cache = None
    solver._links_cache = None


def _seeded(topo, fuel, k: int, speed: float):
    from usdfire.surface.front import FrontSolver
    from usdfire.surface.pipeline import vertex_fuel_term
    from usdfire.fields.speed import SpeedModel
    solver = FrontSolver(topo, vertex_fuel_term(fuel), SpeedModel(base=speed))
    c = (np.arange(k) + 0.5) / k
    cen = topo.corners.mean(axis=1)
    for x in c:
        for y in c:
            f0 = int(np.argmin(np.linalg.norm(cen[:, :2] - [x, y], axis=1)))
            solver.t = 0.0
            solver.add_seed(solver.prepare_seed(f0, cen[f0], 0.0))
    return solver


def _grow(solver, t_end: float) -> None:
    while solver.t < t_end:
        solver.step(min(solver.max_dt(), t_end - solver.t))


def run(quick: bool = False) -> list[dict]:
    import resource

    from usdfire.model import FuelMesh
    from usdfire.surface.topology import build_topology

    n = 80 if quick else 224                      # 2 n^2 = 12.8k / 100.4k triangles
    s = 0.05
    P, F = _plane(n)
    fuel = FuelMesh("/Bench", "Bench", P, F, np.ones(len(P)), np.ones(len(P)), 4.0)
    t0 = time.perf_counter()
    topo = build_topology(P, F)
    t_topo = time.perf_counter() - t0
    rows = []

    # ---- separate fronts, 10k+ vertices ----
    k = 2 if quick else 7                         # quick: coarser steps, fewer fronts
    steps = 10
    solver = _seeded(topo, fuel, k, s)
    _grow(solver, 0.714 * (0.5 / k) / s)
    solver.step(solver.max_dt())                  # warm
    snap = _snapshot(solver)
    n_start = solver.n
    times = {"numpy": [], "drjit": []}
    import usdfire.surface.front_kernels as fk
    default_min = fk.MIN_POINTS
    for mode in ("drjit",):                       # warm-up: compile the walk kernel
        _restore(solver, snap)
        solver.step(solver.max_dt())
    for _ in range(3):                            # interleaved: numpy walk, then the Dr.Jit walk
        for mode in times:
            fk.MIN_POINTS = 10 ** 12 if mode == "numpy" else 0
            _restore(solver, snap)
            vs0, r0 = solver.vertex_steps, solver.repairs
            t = time.perf_counter()
            for _ in range(steps):
                solver.step(solver.max_dt())
            times[mode].append(time.perf_counter() - t)
    fk.MIN_POINTS = default_min
    vsteps = solver.vertex_steps - vs0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    ratio = float(np.median(np.array(times["numpy"]) / np.array(times["drjit"])))
    for mode in ("numpy", "drjit"):
        dt = float(np.median(times[mode]))
        walk_by = "numpy walk" if mode == "numpy" else "Dr.Jit walk forced (front_kernels), the rest numpy"
        rows.append({
            "kernel": "surface.front_step" + (" (Dr.Jit walk)" if mode == "drjit" else ""),
            "size": f"{len(F)} tris, {k * k} fronts, {n_start}->{solver.n} verts",
            "throughput": vsteps / dt, "unit": "vertex-steps/s", "seconds": dt,
            "peak_mem_mb": peak, "bound_fraction": None,
            "notes": f"{steps} sub-steps x 3 from one snapshot, median, interleaved with the other "
                     f"walk (numpy/Dr.Jit per round, median: {ratio:.2f}); normals+speed+walk+stamp+"
                     f"kill+resample, {walk_by}; {solver.repairs - r0} repairs (fronts ~2h apart "
                     f"at the end); topology build {t_topo:.2f}s; peak = process RSS",
        })

    # ---- fronts merging (repairs) ----
    k = 3 if quick else 5
    steps = 20 if quick else 30
    solver = _seeded(topo, fuel, k, s)
    _grow(solver, 0.8 * (0.5 / k) / s)
    solver.step(solver.max_dt())                  # warm
    vs0, r0, fr0, n_start = solver.vertex_steps, solver.repairs, solver.full_repairs, solver.n
    t = time.perf_counter()
    for _ in range(steps):
        solver.step(solver.max_dt())
    dt = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    vsteps = solver.vertex_steps - vs0
    rows.append({
        "kernel": "surface.front_step_merging",
        "size": f"{len(F)} tris, {k * k} fronts merging, {n_start}->{solver.n} verts",
        "throughput": vsteps / dt, "unit": "vertex-steps/s", "seconds": dt,
        "peak_mem_mb": peak, "bound_fraction": None,
        "notes": f"{steps} sub-steps through the fronts' meeting, {solver.repairs - r0} repairs "
                 f"({solver.full_repairs - fr0} whole-mesh); peak = process RSS",
    })
    return rows


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(row)
