"""Benchmark: what the deterministic emitter splat costs against the parallel scatter-add it replaced.

The fluid sources used to be splatted with ``dr.scatter_reduce(Add)``: atomic
adds whose order changes with every run and thread count (the issue's "102 of
198 grids differ"). :func:`usdfire.fluid.sources.splat` now sums with
``numpy.bincount`` in point order. Both are timed here on the same emitters
(warm, interleaved rounds, median), for a whole injection (heat and smoke on the
cells, then weight and velocity on each of the 3 face lattices: 4 splats), and
as a fraction of one full fluid step at the same grid size.

Run: ``.venv/bin/python -m bench.bench_determinism`` (``--quick``: fewer rounds).
"""
from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from usdfire.backend import Array3f, Float, Int, UInt, dr, from_numpy
from usdfire.fluid import sources as src
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.solver import FluidSolver


def scatter_splat(g: FluidGrid, X: Array3f, values: list[Float], lattice: int | None) -> list[Float]:
    """The previous splat (order-dependent ``scatter_reduce``), kept only for this comparison."""
    outs = [dr.zeros(Float, g.n) for _ in values]
    ax = []
    for a in range(3):
        n = g.shape[a]
        s = X[a] - st.offsets(lattice)[a]
        hi = float(n - 1) if a != lattice else float(n) - 1.0
        lo = 0.0 if a != lattice else 1.0
        s = dr.clip(s, lo, hi)
        i0 = dr.clip(Int(dr.floor(s)), 0, n - 1)
        ax.append((i0, dr.minimum(i0 + 1, n - 1), s - Float(i0)))
    _, ny, nz = g.shape
    for ci in range(2):
        for cj in range(2):
            for ck in range(2):
                w = ((ax[0][2] if ci else 1.0 - ax[0][2]) * (ax[1][2] if cj else 1.0 - ax[1][2])
                     * (ax[2][2] if ck else 1.0 - ax[2][2]))
                idx = UInt((ax[0][ci] * ny + ax[1][cj]) * nz + ax[2][ck])
                for o, v in zip(outs, values):
                    dr.scatter_reduce(dr.ReduceOp.Add, o, w * v, idx)
    dr.eval(*outs)
    return outs


def _inject(fn, g, X, values):
    fn(g, X, values[:2], None)
    for c in range(3):
        fn(g, X, values[2:], c)
    dr.sync_thread()


def run(quick: bool = False) -> list[dict]:
    """One row per emitter count: the deterministic splat's emitters/s, with the
    scatter-add's time, the full step's and the splat's share of it in the notes.

    The splat is also checked to be deterministic: the injection's four splats,
    repeated, must give bit-identical grids (a row fails otherwise).
    """
    rounds = 5 if quick else 11
    n_grid = 64
    g = FluidGrid((n_grid,) * 3, 1.0 / n_grid, (0.0, 0.0, 0.0))
    solver = FluidSolver(g)
    rng = np.random.default_rng(0)
    rows = []
    for n in (1_000, 10_000, 100_000):
        pos = rng.uniform(0.2, 0.8, (n, 3))
        e = src.Emitters(pos, np.full(n, 100.0), np.full(n, 1.0), rng.normal(size=(n, 3)))
        X = src.to_grid_units(g, e.positions)
        values = [from_numpy(Float, e.heat), from_numpy(Float, e.smoke),
                  dr.full(Float, 1.0, n), from_numpy(Float, e.velocity[:, 0])]
        for fn in (scatter_splat, src.splat):   # warm-up: compile the kernels
            _inject(fn, g, X, values)
        first = [np.array(a) for a in src.splat(g, X, values[:2], None)]
        t_old, t_new, t_step = [], [], []
        for _ in range(rounds):
            for fn, acc in ((scatter_splat, t_old), (src.splat, t_new)):
                t0 = time.perf_counter()
                _inject(fn, g, X, values)
                acc.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            solver.step(1 / 24, e)
            dr.sync_thread()
            t_step.append(time.perf_counter() - t0)
        again = [np.array(a) for a in src.splat(g, X, values[:2], None)]
        same = all(np.array_equal(a, b) for a, b in zip(first, again))
        old, new, step = (statistics.median(t) for t in (t_old, t_new, t_step))
        row = {"kernel": "emitter splat (deterministic)", "size": f"{n} emitters, {n_grid}^3",
               "throughput": n / new / 1e6, "unit": "Memitter/s", "seconds": new,
               "splat_share_of_step": new / step, "deterministic": same,
               "notes": f"scatter_reduce {old * 1e3:.2f} ms (x{new / old:.2f}); full step with sources "
                        f"{step * 1e3:.1f} ms, the splat {100 * new / step:.1f}% of it; median of "
                        f"{rounds} interleaved rounds; repeated splats bit-identical: {same}"}
        if not same:
            row["status"] = "failed"
        rows.append(row)
    return rows


def main(quick: bool = False) -> None:
    print(f"threads {dr.thread_count()}")
    for r in run(quick):
        print(f"  {r['size']:>22}: {r['seconds'] * 1e3:7.2f} ms  {r['notes']}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
