"""Benchmark: stable-fluids kernels and steps at 64³ / 128³ / 256³ against measured bandwidth.

Each kernel is timed after a warm-up (the first launch compiles it), best of
``repeats``, with ``dr.sync_thread()`` so the time covers the work. Bandwidth
fractions use the nominal FP32 bytes per cell of docs/validation.md (scalar
advection 20, vector self-advection 36, divergence 16, gradient subtract 28,
Jacobi sweep 12) and, for one CG iteration, 56 (stencil 8, two dots 12,
three axpys 36), divided by the fused triad of :func:`measure_triad_gbs`
measured in the same run. MacCormack and RK2 traces do more work per cell
than the nominal bytes; their fractions are quoted on the same nominal bytes
(so they read as "effective" bandwidth).

Peak memory: the process's peak RSS (``resource.getrusage``) after each size,
and the solver's state footprint (3 face velocities, density, temperature, q).

The kernel rows above are *warm*: best of repeated calls, so at 128³ the
fields (24 MB a velocity) sit in this machine's large L3. The ``(cold)``
rows time the 128³ semi-Lagrangian advections right after a triad pass that
evicts the caches, each call against that triad
(:func:`bench.common.interleaved_fraction`), next to the same kernel's 39
gathers with no arithmetic (the floor the gathers put on it).

Run: ``.venv/bin/python -m bench.bench_fluid`` (``--quick``: 64³ and 128³ only,
fewer repeats; the full run adds 256³ kernels and a 256³ step).
"""
from __future__ import annotations

import resource
import sys
import time

import numpy as np

from usdfire.backend import Float, dr, from_numpy
from usdfire.fluid import advect as adv
from usdfire.fluid import linsolve as ls
from usdfire.fluid import project as prj
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.solver import FluidParams, FluidSolver
from usdfire.fluid.sources import Emitters
from bench.common import TriadProbe, interleaved_fraction, measure_triad_gbs


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _time(fn, repeats: int) -> float:
    fn()
    dr.sync_thread()
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        dr.sync_thread()
        best = min(best, time.perf_counter() - t0)
    return best


def _fields(g: FluidGrid):
    rng = np.random.default_rng(0)
    vel = tuple(st.zero_walls(g, from_numpy(Float, rng.uniform(-1, 1, g.n).astype(np.float32) * g.h * 20), c)
                for c in range(3))
    q = from_numpy(Float, rng.uniform(0, 1, g.n).astype(np.float32))
    dr.eval(*vel, q)
    vel, _, _ = prj.project(g, vel, tol=1e-3, max_iter=100)
    return vel, q


def _row(kernel, size, n, sec, bytes_per_cell, triad, notes="", unit="Mcell/s"):
    bf = None
    if bytes_per_cell:
        bf = bytes_per_cell * n / sec / 1e9 / triad
    return {"kernel": kernel, "size": size, "throughput": n / sec / 1e6, "unit": unit, "seconds": sec,
            "peak_mem_mb": _peak_rss_mb(), "bound_fraction": bf, "notes": notes}


def _vector_gathers_only(g: FluidGrid, vel):
    """The 39 gathers of the fused SL/euler vector self-advection with none of its arithmetic.

    Per face lattice: the 5 face-velocity fetches of :func:`stencil.face_velocities`
    (real indices) and the 8 trilinear corners around the sample, the lower
    corner moved by -1 on each axis where that axis' velocity component is
    negative (the cell a backtrace lands in at CFL < 1); the fetched values
    are summed. The kernel's floor: what the gathers alone cost.
    """
    us = st.face_velocities(g, vel)
    i, j, k = st.coords(g)
    _, ny, nz = g.shape
    idx = st.linear(g, i, j, k)
    out = []
    for c in range(3):
        comps = us(c, raw=True)
        acc = Float(0.0)
        for v, _w in comps:
            acc += v
        lo = idx
        for a, stride in enumerate((ny * nz, nz, 1)):
            lo = dr.select((comps[a][0] < 0) & ((i, j, k)[a] > 0), lo - stride, lo)
        for off in (0, 1, nz, nz + 1, ny * nz, ny * nz + 1, ny * nz + nz, ny * nz + nz + 1):
            acc += dr.gather(Float, vel[c], dr.minimum(lo + off, g.n - 1))
        out.append(acc)
    dr.eval(*out)
    return out


def _interleaved_row(kernel, size, n, block, bytes_per_cell, probe, notes=""):
    r = interleaved_fraction(block, bytes_per_cell * n, 7, probe)
    return {"kernel": kernel, "size": size, "throughput": n / r["seconds"] / 1e6, "unit": "Mcell/s",
            "seconds": r["seconds"], "peak_mem_mb": _peak_rss_mb(), "bound_fraction": r["fraction"],
            "fractions": r["fractions"],
            "notes": f"{notes}; cold: median of 7 calls, each right after a triad that evicts the "
                     f"caches (IQR {r['q25']:.2f}-{r['q75']:.2f}, triad median {r['triad_gbs']:.1f} GB/s)"}


def bench_vector_advection_bound(res: int, probe: TriadProbe) -> list[dict]:
    """SL vector self-advection against the triad re-measured before every call, and its gather floor."""
    g = FluidGrid((res, res, res), 1.0 / res, (0.0, 0.0, 0.0), "fixed")
    vel, q = _fields(g)
    dt = 0.5 / res
    size = f"{res}^3"
    sync = dr.sync_thread
    return [
        _interleaved_row("advect_velocity (cold)", size, g.n,
                         lambda: (adv.advect_velocity(g, vel, dt), sync()), 36, probe, "SL/euler (Stam)"),
        _interleaved_row("advect_scalar (cold)", size, g.n,
                         lambda: (adv.advect_scalar(g, q, vel, dt), sync()), 20, probe, "SL/euler (Stam)"),
        _interleaved_row("advect_velocity gathers only (floor)", size, g.n,
                         lambda: (_vector_gathers_only(g, vel), sync()), 36, probe,
                         "the 39 gathers of the fused kernel, no weights or lerps"),
    ]


def bench_kernels(res: int, triad: float, repeats: int) -> list[dict]:
    g = FluidGrid((res, res, res), 1.0 / res, (0.0, 0.0, 0.0), "fixed")
    n, size = g.n, f"{res}^3"
    vel, q = _fields(g)
    dt = 0.5 / res / 1.0   # ~10 cells/s * dt: about half a cell per step
    rows = []
    for scheme, trace, tag in (("semi-lagrangian", "euler", "SL/euler (Stam)"),
                               ("maccormack", "rk2", "MacCormack/RK2 (default)")):
        t = _time(lambda: adv.advect_scalar(g, q, vel, dt, scheme, trace), repeats)
        rows.append(_row("advect_scalar", size, n, t, 20, triad, tag))
        t = _time(lambda: adv.advect_velocity(g, vel, dt, scheme, trace), repeats)
        rows.append(_row("advect_velocity", size, n, t, 36, triad, tag))
    t = _time(lambda: prj.divergence(g, vel), repeats)
    rows.append(_row("divergence", size, n, t, 16, triad))
    t = _time(lambda: prj.subtract_gradient(g, vel, q), repeats)
    rows.append(_row("gradient_subtract", size, n, t, 28, triad))
    t = _time(lambda: ls.jacobi_sweep(g, q, q), repeats)
    rows.append(_row("jacobi_sweep", size, n, t, 12, triad))
    div = prj.divergence(g, vel)
    t = _time(lambda: prj.solve_pressure(g, div, tol=0.0, max_iter=16, multigrid=False),
              max(1, repeats // 2)) / 16
    rows.append(_row("cg_iteration", size, n, t, 56, triad, "plain CG iteration (5 kernels, 2 reductions)"))
    t = _time(lambda: prj.solve_pressure(g, div, tol=0.0, max_iter=4), max(1, repeats // 2)) / 4
    rows.append(_row("pcg_iteration", size, n, t, None, triad,
                     "CG + multigrid V-cycle (2+2 damped Jacobi per level); ~8-25 per projection"))
    return rows


def bench_step(res: int, triad: float, steps: int = 3) -> dict:
    g = FluidGrid((res, res, res), 2.0 / res, (-1.0, 0.0, -1.0), "fixed")
    solver = FluidSolver(g, FluidParams(buoyancy=0.05, cooling=0.5))
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, (2000, 3)) * 0.2 + [0.0, 0.3, 0.0]
    e = Emitters.from_tuple((p, np.full(2000, 1.0), np.full(2000, 1e-3), np.tile([0.0, 1.0, 0.0], (2000, 1))))
    dt = 1.0 / 48
    solver.step(dt, e)          # warm-up: compiles every kernel
    dr.sync_thread()
    times, iters = [], []
    for _ in range(steps):
        t0 = time.perf_counter()
        s = solver.step(dt, e)
        dr.sync_thread()
        times.append(time.perf_counter() - t0)
        iters.append(s.pressure_iterations)
    sec = float(np.median(times))
    state_mb = 6 * g.n * 4 / 2**20
    return {"kernel": "step", "size": f"{res}^3", "throughput": g.n / sec / 1e6, "unit": "Mcell/s",
            "seconds": sec, "peak_mem_mb": _peak_rss_mb(), "bound_fraction": None,
            "notes": f"full step (MacCormack/RK2, 2000 emitters), CG iterations {iters}, "
                     f"state {state_mb:.0f} MB, triad {triad:.1f} GB/s"}


def run(quick: bool = False) -> list[dict]:
    triad = measure_triad_gbs(16 * 1024 * 1024 if quick else 64 * 1024 * 1024)
    rows = [{"kernel": "triad", "size": "64M float32", "throughput": triad, "unit": "GB/s",
             "seconds": 12 * 64 * 2**20 / triad / 1e9, "peak_mem_mb": _peak_rss_mb(), "bound_fraction": 1.0,
             "notes": f"a = b + s*c, Dr.Jit, {dr.thread_count()} threads"}]
    sizes = (64, 128) if quick else (64, 128, 256)
    for r in sizes:
        rows += bench_kernels(r, triad, repeats=2 if quick else 4)
    for r in sizes:
        rows.append(bench_step(r, triad, steps=1 if (quick or r == 256) else 3))
    rows += bench_vector_advection_bound(64 if quick else 128,
                                         TriadProbe(16 * 1024 * 1024 if quick else 64 * 1024 * 1024))
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    for row in run(quick="--quick" in argv):
        bf = row["bound_fraction"]
        print(f"{row['kernel']:18s} {row['size']:11s} {row['throughput']:9.2f} {row['unit']:8s} "
              f"{row['seconds'] * 1e3:9.2f} ms  bw {('%.2f' % bf) if bf is not None else '  - '}  "
              f"rss {row['peak_mem_mb']:7.0f} MB  {row['notes']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
