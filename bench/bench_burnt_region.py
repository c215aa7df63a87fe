"""Benchmark: what the exact burnt region costs — fronts and flame planting on a ~100k-triangle mesh.

The bumpy 224 × 224 grid of :mod:`bench.bench_surface` (100,352 triangles),
three ignitions, 12 frames at 24 fps (spread 0.3 units/s), then flame births
over the run (``plant_births``, 2000 flames per unit², 0.5 s lifetime). Three
variants, interleaved, twice each (the median counts):

* ``vertex``: the per-vertex record only (``lattice_level=1``: no lattice stamping,
  planting on the interpolated vertex field) — the old behaviour;
* ``auto``: the level the mesh gets by default (:func:`usdfire.fields.arrival.choose_level`;
  1 on a mesh this fine, so the stamper is idle);
* ``lattice4``: a level-4 lattice forced on every face (15 nodes per face), the
  cost of the construction where it is active.

The row reports the ratios to ``vertex`` (the issue's bound: ≤ 1.5×).

Run: ``.venv/bin/python -m bench.bench_burnt_region`` (``--quick``: a 100 × 100 grid).
"""
from __future__ import annotations

import sys
import time

import numpy as np


def _case(n: int):
    from bench.bench_surface import _plane
    from usdfire.model import FuelMesh, Ignition

    P, F = _plane(n)
    fuel = FuelMesh("/Bench", "Bench", P, F.astype(np.int64), np.ones(len(P)), np.ones(len(P)), 4.0)
    seeds = np.array([[0.3, 0.3, 0.0], [0.7, 0.4, 0.0], [0.5, 0.75, 0.0]])
    c = P[F].mean(axis=1)
    faces = [int(np.argmin(np.linalg.norm(c - s, axis=1))) for s in seeds]
    ig = Ignition(path="/Ig", target="/Bench", time=0.0, points=seeds, surface_points=seeds,
                  faces=np.array(faces))
    return fuel, [ig]


def _one(fuel, ignitions, level, frames):
    from usdfire.fields.speed import SpeedModel
    from usdfire.flames import planting
    from usdfire.surface.pipeline import simulate_fuel

    t = time.perf_counter()
    res = simulate_fuel(fuel, ignitions, SpeedModel(base=0.3), frames, lattice_level=level)
    arrival = res.lattice if res.lattice.level > 1 else res.arrival_time
    rng = np.random.default_rng(1)
    born = 0
    for t0, t1 in zip(frames[:-1], frames[1:]):
        born += len(planting.plant_births(fuel, arrival, t0, t1, 2000.0 / 0.5, rng))
    return time.perf_counter() - t, born, res.lattice.level


def run(quick: bool = False) -> list[dict]:
    n = 100 if quick else 224
    fuel, ignitions = _case(n)
    frames = np.arange(13) / 24.0
    variants = {"vertex": 1, "auto": None, "lattice4": 4}
    _one(fuel, ignitions, 1, frames[:3])                 # warm (imports, caches)
    times = {k: [] for k in variants}
    info = {}
    for _ in range(2):
        for k, lv in variants.items():
            dt, born, level = _one(fuel, ignitions, lv, frames)
            times[k].append(dt)
            info[k] = (born, level)
    med = {k: float(np.median(v)) for k, v in times.items()}
    base = med["vertex"]
    return [{
        "kernel": "surface.burnt_region",
        "size": f"{len(fuel.faces)} tris, 3 fronts, 12 frames + flame births",
        "throughput": base / med["lattice4"], "unit": "x (vertex / lattice4 time)",
        "seconds": med["lattice4"], "peak_mem_mb": None, "bound_fraction": None,
        "notes": (f"vertex {base:.2f}s ({info['vertex'][0]} births); auto (level "
                  f"{info['auto'][1]}) {med['auto']:.2f}s = {med['auto'] / base:.2f}x; level-4 "
                  f"lattice {med['lattice4']:.2f}s = {med['lattice4'] / base:.2f}x "
                  f"({info['lattice4'][0]} births); interleaved, median of 2"),
    }]


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(row)
