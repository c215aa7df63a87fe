"""Scaling: how cost grows with work (usdfire only; rows carry ``scaling``, ``work``, ``work_unit``).

* ``fluid step vs grid``: the smoke step of :mod:`bench.peers_fluid` (first-order
  semi-Lagrangian, fixed ``SCALING_CG_ITERS`` CG iterations so work per cell is
  constant) at 64³, 128³ and (full run only) 256³. Linear scaling = constant
  seconds per cell.
* ``front vs mesh``: :func:`usdfire.surface.pipeline.simulate_fuel` on a flat
  unit square of 10k, 100k and (full run only) 1M triangles, one seed in the
  middle, speed 1 unit/s, run until the front circle has radius 0.3. The front
  has ~1/h vertices and needs ~1/h sub-steps (CFL), so the vertex-steps — and
  the work — grow like the triangle count; seconds per triangle should stay
  flat. The notes give vertex-steps/s as well.
"""
from __future__ import annotations

import time

import numpy as np

from bench.common import PeakMemory, skipped_row, time_left, timeit_stats

SCALING_CG_ITERS = 32
FRONT_RADIUS = 0.3


def _plane(tris: int):
    m = max(2, int(round(np.sqrt(tris / 2.0))))
    x = np.linspace(0.0, 1.0, m + 1)
    X, Z = np.meshgrid(x, x, indexing="ij")
    pts = np.stack([X.ravel(), np.zeros(X.size), Z.ravel()], axis=1)
    idx = np.arange((m + 1) ** 2).reshape(m + 1, m + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])   # +y normals
    return pts, faces.astype(np.int64)


def front_case(tris: int) -> dict:
    from usdfire.model import FuelMesh, Ignition
    from usdfire.surface.pipeline import simulate_fuel
    from usdfire.fields.speed import SpeedModel
    pts, faces = _plane(tris)
    V = len(pts)
    fuel = FuelMesh(path="/Bench/Plane", name="Plane", points=pts, faces=faces, density=np.ones(V),
                    oxygen=np.ones(V), burn_duration=1e9)
    cen = pts[faces].mean(axis=1)
    f0 = int(np.argmin(np.sum((cen - [0.5, 0.0, 0.5]) ** 2, axis=1)))
    ig = Ignition(path="/Bench/Ignition", target=fuel.path, points=cen[f0:f0 + 1],
                  surface_points=cen[f0:f0 + 1], faces=np.array([f0]), time=0.0)
    speed = SpeedModel(base=1.0, wind_factor=0.0, slope_factor=0.0, up=None)
    with PeakMemory() as pm:
        t0 = time.perf_counter()
        res = simulate_fuel(fuel, [ig], speed, np.array([0.0, FRONT_RADIUS]))
        sec = time.perf_counter() - t0
    vs = int(getattr(res, "vertex_steps", 0))
    return {"kernel": "front propagation (plane, one seed)", "size": f"{len(faces) // 1000}k tris",
            "throughput": vs / sec if vs else len(faces) / sec, "unit": "vertex-steps/s" if vs else "tris/s",
            "seconds": sec, "peak_mem_mb": pm.delta_mb, "bound_fraction": None, "scaling": "front vs mesh",
            "work": float(len(faces)), "work_unit": "tris",
            "notes": f"{vs} vertex-steps, {getattr(res, 'substeps', '?')} sub-steps, topology build included"}


def fluid_case(n: int, repeat: int) -> dict:
    from bench.peers_fluid import Usdfire
    with PeakMemory() as pm:
        tool = Usdfire(n, cg_iters=SCALING_CG_ITERS)
        tool.step()                          # moving flow; also compiles (kernels are size-independent)
        st = timeit_stats(tool.step, warmup=0, repeat=repeat)
    return {"kernel": f"smoke step (SL + {SCALING_CG_ITERS} CG iters)", "size": f"{n}^3",
            "throughput": n ** 3 / st["median"] / 1e6, "unit": "Mcell/s", "seconds": st["median"],
            "spread": st["spread"], "peak_mem_mb": pm.delta_mb, "bound_fraction": None,
            "scaling": "fluid step vs grid", "work": float(n ** 3), "work_unit": "cells",
            "notes": f"{len(st['times'])} timed steps"}


def run(quick: bool = False) -> list[dict]:
    rows = []
    # largest cases last, each only if the module's time limit leaves room for it
    cases = [("fluid", 64, 3), ("fluid", 128, 2), ("front", 10_000, 0), ("front", 100_000, 0)]
    if not quick:
        cases += [("front", 1_000_000, 0), ("fluid", 256, 1)]
    for kind, size, rep in cases:
        need = 1.2 * (size / 64) ** 3 * (rep + 1) if kind == "fluid" else 60.0 * size / 1e6
        if time_left() < need:
            rows.append(skipped_row(f"{kind} scaling", str(size), need, scaling=kind))
            continue
        try:
            rows.append(fluid_case(size, rep) if kind == "fluid" else front_case(size))
        except Exception as exc:  # one size failing keeps the others
            rows.append({"kernel": f"{kind} scaling", "size": str(size), "throughput": None, "unit": "",
                         "status": "failed", "scaling": kind, "notes": f"{type(exc).__name__}: {str(exc)[:200]}"})
    return rows


if __name__ == "__main__":
    import argparse

    from bench.common import print_rows
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    print_rows(run(quick=ap.parse_args().quick))
