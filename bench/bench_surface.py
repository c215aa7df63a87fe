"""Benchmark: fire-front vertex-steps per second, the numpy reference and the Dr.Jit step
side by side, on ~100k and ~1M triangles.

A gently bumpy n x n grid (2 n^2 triangles: n = 224 gives 100,352, n = 708 gives
1,002,528, the same surface finer), two cases:

* ``surface.front_step`` -- 7 x 7 seeds grown to 0.714 of half their spacing
  (radius ~10 edge lengths at 100k), then 10 timed sub-steps (``step``: normals,
  speed, face walk, stamping, kill test, resampling) that end before neighbouring
  fronts meet (no repair expected: the row reports how many happened). The solvers
  restart from one snapshot of the state, 3 rounds interleaved (numpy, Dr.Jit with
  the process's LLVM threads, Dr.Jit with 1 thread, numpy, ...); the medians count
  and each row gives its median per-round ratio to numpy. (Dr.Jit's N LLVM threads
  are N - 1 pool workers and the calling thread, which runs work items while it
  waits; a ~14k-lane kernel is split into 4 work items, so at the default 2 the
  worker and the calling thread share the kernels of the 100k case. On a loaded
  machine the worker waits for a core at every kernel; 1 thread has no worker.
  Each Dr.Jit round starts with one untimed step: a new thread count restarts the
  pool.) On 1M
  triangles the fronts hold ~3x the vertices: cost linear in the front means the
  same vertex-steps/s.
* ``surface.front_step_merging`` -- 5 x 5 seeds grown to 0.8 of half their spacing,
  then 30 timed sub-steps through the merging of neighbouring fronts (repairs of
  the front topology included; Dr.Jit hands those to the numpy reference), numpy
  and Dr.Jit interleaved the same way.

Throughput = front vertices x sub-steps / second. The Dr.Jit solver's state upload
(once per run in the pipeline, again after each repair) is outside the timed steps of
``front_step`` and inside those of ``front_step_merging``; it compiles nothing
(``usdfire.backend.from_numpy`` aligns it like Dr.Jit's own memory), so round 0 is
the only one that compiles kernels.

Run: ``.venv/bin/python -m bench.bench_surface`` (``--quick``: 12.8k and 51k triangles).
"""
from __future__ import annotations

import sys
import time

import numpy as np

_STATE = ("pos", "face", "dirv", "pinned", "loop", "arrival", "t", "t_floor",
          "vertex_steps", "repairs", "full_repairs")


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


def _pair(topo, fuel, k: int, t_grow: float, s: float = 0.05):
    """(numpy solver, Dr.Jit solver, snapshot) with k x k fronts grown to ``t_grow``."""
    from usdfire.surface.front import FrontSolver
    from usdfire.surface.front_drjit import DrJitFrontSolver, make_front_solver
    grower = _seeded(topo, fuel, k, s)
    if topo.n_faces >= 200_000:                   # grow the large case with the faster step
        fast = make_front_solver(topo, grower.fuel, grower.speed_model, backend="drjit")
        _restore(fast, _snapshot(grower))
        grower = fast
    _grow(grower, t_grow)
    snap = _snapshot(grower)
    ref = FrontSolver(topo, grower.fuel, grower.speed_model)
    dj = DrJitFrontSolver(topo, grower.fuel, grower.speed_model)
    return ref, dj, snap


def _rounds(solvers: dict, snap: dict, steps: int, rounds: int = 3) -> dict:
    """Seconds per round of ``steps`` sub-steps from ``snap``, interleaved; plus the counters."""
    from usdfire.backend import dr
    threads = dr.thread_count()
    out = {m: {"t": [], "vs": 0, "rep": 0, "n_end": 0} for m in solvers}
    for r in range(rounds + 1):                   # round 0 warms up (kernels compiled on first use)
        for m, solver in solvers.items():
            dr.set_thread_count(1 if m == "drjit_1t" else threads)
            if hasattr(solver, "_to_drjit"):
                # a new thread count restarts Dr.Jit's thread pool: one untimed step
                # from the snapshot starts its workers, as a running pipeline has them
                _restore(solver, snap)
                solver.step(solver.max_dt())
            _restore(solver, snap)
            if hasattr(solver, "_to_drjit"):
                solver._to_drjit()                # the state upload, once per run
            vs0, r0 = solver.vertex_steps, solver.repairs
            t = time.perf_counter()
            for _ in range(steps):
                solver.step(solver.max_dt())
            dt = time.perf_counter() - t
            if r:
                o = out[m]
                o["t"].append(dt)
                o["vs"], o["rep"], o["n_end"] = solver.vertex_steps - vs0, solver.repairs - r0, solver.n
    dr.set_thread_count(threads)
    return out


def _rows(kernel: str, size: str, res: dict, steps: int, extra: str) -> list[dict]:
    import resource
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    from usdfire.backend import dr
    ratio = {m: float(np.median(np.array(res["numpy"]["t"]) / np.array(res[m]["t"]))) for m in res}
    label = {"numpy": ("", "numpy reference"),
             "drjit": (" (Dr.Jit)", f"Dr.Jit step, resident state, {dr.thread_count()} LLVM threads"),
             "drjit_1t": (" (Dr.Jit, 1 thread)", "Dr.Jit step, resident state, 1 LLVM thread")}
    rows = []
    for m in res:
        o = res[m]
        dt = float(np.median(o["t"]))
        rows.append({
            "kernel": kernel + label[m][0],
            "size": size + f"->{o['n_end']} verts",
            "throughput": o["vs"] / dt, "unit": "vertex-steps/s", "seconds": dt,
            "peak_mem_mb": peak, "bound_fraction": None,
            "notes": f"{steps} sub-steps x {len(o['t'])} from one snapshot, median, interleaved with "
                     f"the others (speed-up over numpy, median per round: {ratio[m]:.2f}x); "
                     f"{label[m][1]}; {o['rep']} repairs; {extra}; peak = process RSS",
        })
    return rows


def run(quick: bool = False) -> list[dict]:
    from usdfire.model import FuelMesh
    from usdfire.surface.topology import build_topology

    s = 0.05
    rows = []
    for n in ((80, 160) if quick else (224, 708)):   # 12.8k/51k, 100k/1.0M triangles
        P, F = _plane(n)
        fuel = FuelMesh("/Bench", "Bench", P, F, np.ones(len(P)), np.ones(len(P)), 4.0)
        t0 = time.perf_counter()
        topo = build_topology(P, F)
        t_topo = time.perf_counter() - t0
        k, steps = (2 if n == 80 else 7), 10
        ref, dj, snap = _pair(topo, fuel, k, 0.714 * (0.5 / k) / s, s)
        res = _rounds({"numpy": ref, "drjit": dj, "drjit_1t": dj}, snap, steps)
        rows += _rows("surface.front_step" + ("" if n in (80, 224) else " (fine mesh)"),
                      f"{len(F)} tris, {k * k} fronts, {len(snap['face'])}", res, steps,
                      f"fronts apart at the end; topology build {t_topo:.2f}s")
        if n not in (80, 224):
            continue
        # ---- fronts merging (repairs) ----
        k = 3 if quick else 5
        steps = 20 if quick else 30
        ref, dj, snap = _pair(topo, fuel, k, 0.8 * (0.5 / k) / s, s)
        res = _rounds({"numpy": ref, "drjit": dj, "drjit_1t": dj}, snap, steps, rounds=1 if quick else 3)
        rows += _rows("surface.front_step_merging", f"{len(F)} tris, {k * k} fronts merging, "
                      f"{len(snap['face'])}", res, steps, "through the fronts' meeting")
    return rows


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(row)
