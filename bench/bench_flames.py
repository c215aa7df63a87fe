"""Flames benchmark: skeleton particles updated per second (wind evaluation included).

Rows:

* ``skeletons_dr``   the fused Dr.Jit kernel (usdfire.flames.kernels) building
  10k flames × 8 particles in a wind of uniform + vortex + turbulence (32
  curl-noise modes) + buoyancy; one particle update = one wind evaluation and
  one normalised step.
* ``skeletons_numpy`` the numpy reference (usdfire.flames.skeleton) on the same input.
* ``pipeline_frame`` flames.pipeline.simulate on a burning plane holding ~10k
  live flames: seconds per written frame (planting, lifetimes, detach drift,
  skeletons, MemorySink record), as flames × particles per second.
* ``triad``          fused a = b + s·c over 64M float32 (Dr.Jit), the machine's
  memory bandwidth for the ``bound_fraction`` column.

``bound_fraction`` is the fraction of triad bandwidth the kernel's compulsory
traffic represents (48 B per particle: 3 float64 read + 3 written); the
skeleton kernel is compute-bound (32 cosines per particle), so it is small.

Run: ``.venv/bin/python -m bench.bench_flames [--quick]``.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from usdfire.backend import BACKEND
from usdfire.flames.kernels import skeletons_dr
from usdfire.flames.pipeline import simulate
from usdfire.solver_params import flames_params
from usdfire.flames.skeleton import build_skeletons
from usdfire.fields.wind import default_buoyancy, flame_wind, up_direction
from usdfire.model import (FuelMesh, MemorySink, Settings, SimInputs, StageInfo, WindBasis)
from bench.common import measure_triad_gbs, peak_memory_mb as _peak_mb

BYTES_PER_PARTICLE = 48.0


def _wind(path, kind, **kw):
    d = np.asarray(kw.pop("direction", (1.0, 0.0, 0.0)), dtype=np.float64)
    return WindBasis(path, kind, np.asarray(kw.pop("origin", (0.0, 0.0, 0.0)), dtype=np.float64),
                     d / np.linalg.norm(d), np.zeros(1), np.array([kw.pop("speed", 1.0)]),
                     kw.pop("radius", 0.0), kw.pop("frequency", 1.0), kw.pop("seed", 0))


def _inputs(fuels=(), end=24.0, **kw) -> SimInputs:
    st = StageInfo("", "World", "Z", 1.0, 24.0, 0.0, end)
    se = Settings("/World/Fire", 0.0, end, 24.0, **kw)
    winds = [_wind("/W/u", "uniform", speed=0.5), _wind("/W/v", "vortex", direction=(0, 0, 1), speed=0.3, radius=2.0),
             _wind("/W/t", "turbulence", speed=0.4, frequency=2.0, seed=1)]
    return SimInputs(st, se, list(fuels), [], [], winds)


def _time(fn, repeats: int) -> float:
    fn()                                            # warm-up (kernel compile)
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def _plane(n: int) -> FuelMesh:
    xs = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)
    v = len(pts)
    return FuelMesh("/World/Plane", "Plane", pts, faces, np.ones(v), np.ones(v), 100.0)


class _Arrival:
    def __init__(self, fuel):
        self.fuel = fuel
        self.arrival_time = np.full(fuel.vertex_count, -10.0)


def run(quick: bool = False) -> list[dict]:
    rows = []
    triad = measure_triad_gbs(16 * 1024 * 1024 if quick else 64 * 1024 * 1024)
    rows.append(dict(kernel="triad", size="16M f32" if quick else "64M f32", throughput=triad,
                     unit="GB/s", seconds=0.0, peak_mem_mb=_peak_mb(), bound_fraction=1.0,
                     notes=f"Dr.Jit {BACKEND}, fused a = b + s*c, best of 5"))

    n_f, n = 10_000, 8
    inp = _inputs()
    up = up_direction(inp.gravity)
    b = default_buoyancy(inp.gravity, 0.2)
    rng = np.random.default_rng(0)
    roots = rng.uniform(-1, 1, (n_f, 3))
    lengths = rng.uniform(0.0, 0.25, n_f)
    reps = 3 if quick else 20
    dt = _time(lambda: skeletons_dr(inp, roots, lengths, n, 0.3, b, up), reps)
    thr = n_f * n / dt
    rows.append(dict(kernel="skeletons_dr", size=f"{n_f} flames x {n} particles", throughput=thr,
                     unit="particle updates/s", seconds=dt, peak_mem_mb=_peak_mb(),
                     bound_fraction=thr * BYTES_PER_PARTICLE / (triad * 1e9),
                     notes=f"Dr.Jit {BACKEND} float64; wind uniform+vortex+turbulence(32 modes)+buoyancy"))
    dtn = _time(lambda: build_skeletons(roots, lengths, n, lambda x, t: flame_wind(inp, x, t, b), 0.3, up),
                1 if quick else 5)
    thrn = n_f * n / dtn
    rows.append(dict(kernel="skeletons_numpy", size=f"{n_f} flames x {n} particles", throughput=thrn,
                     unit="particle updates/s", seconds=dtn, peak_mem_mb=_peak_mb(),
                     bound_fraction=thrn * BYTES_PER_PARTICLE / (triad * 1e9),
                     notes="numpy reference, same wind"))

    # whole pipeline: a plane burning steadily with density*area = 10k live flames
    frames = 6 if quick else 24
    fuel = _plane(40)
    pinp = _inputs([fuel], end=float(frames - 1), flames_density=10_000.0, flames_lifetime=1.0,
                   spread_speed=0.1, seed=1)
    sink = MemorySink()
    prm = flames_params(pinp.settings)
    t0 = time.perf_counter()
    res = simulate(pinp, prm, sink, {fuel.path: _Arrival(fuel)})
    total = time.perf_counter() - t0
    live = np.mean([len(f.ids) for f in res.frames])
    # the run also pre-rolls 1.2 lifetimes (29 sub-steps) before the first frame
    per_frame = total / frames
    rows.append(dict(kernel="pipeline_frame", size=f"~{live:.0f} live flames x {n} particles",
                     throughput=live * n / per_frame, unit="particle updates/s (whole pipeline)",
                     seconds=per_frame, peak_mem_mb=_peak_mb(), bound_fraction=None,
                     notes=f"{frames} frames incl. pre-roll of 1.2 s; seconds = wall / frames"))
    return rows


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(row)
