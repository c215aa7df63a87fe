"""Pipeline benchmarks: OpenVDB writes and the shipped example end to end.

Rows:

* ``vdb_write``   :func:`usdfire.stage.vdb.write_vdb` of a 128³ float grid plus a
  128³ vec3 grid (the Smoke volume's payload): voxels written per second, and
  the fraction of triad bandwidth its 16 B/voxel of input represent (OpenVDB
  compresses and builds a tree, so it is far from memory-bound).
* ``vdb_read``    :func:`usdfire.stage.vdb.read_vdb` of the same file.
* ``example_simulate`` ``usdfire simulate examples/sphere/scene.usda`` (fronts +
  flames, 96 frames, layer written): frames per second of the whole job.

Run: ``.venv/bin/python -m bench.bench_pipeline [--quick]``.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import PeakMemory, measure_triad_gbs, print_rows, timeit
from usdfire.model import Grid
from usdfire.stage.vdb import read_vdb, write_vdb

ROOT = Path(__file__).resolve().parents[1]


def _vdb_rows(n: int, bound: float) -> list[dict]:
    rng = np.random.default_rng(0)
    dens = rng.random((n, n, n), dtype=np.float32)
    vel = rng.standard_normal((n, n, n, 3), dtype=np.float32)
    grids = {"density": Grid(dens, 0.01, np.zeros(3)), "vel": Grid(vel, 0.01, np.zeros(3))}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "smoke.vdb"
        with PeakMemory() as mem:
            med, spread = timeit(lambda: write_vdb(path, grids), warmup=1, repeat=3)
        vox = n ** 3 / med
        rows.append({"kernel": "vdb_write", "size": f"{n}^3 float + vec3", "throughput": vox,
                     "unit": "voxels/s", "seconds": med, "spread": spread, "peak_mem_mb": mem.peak_mb,
                     "bound_fraction": vox * 16 / (bound * 1e9), "bytes_per_unit": 16,
                     "notes": f"file {path.stat().st_size / 1e6:.0f} MB"})
        med, spread = timeit(lambda: read_vdb(path), warmup=1, repeat=3)
        vox = n ** 3 / med
        rows.append({"kernel": "vdb_read", "size": f"{n}^3 float + vec3", "throughput": vox,
                     "unit": "voxels/s", "seconds": med, "spread": spread,
                     "bound_fraction": vox * 16 / (bound * 1e9), "bytes_per_unit": 16, "notes": ""})
    return rows


def _example_row() -> dict:
    from usdfire.sim import simulate_to_layer

    scene = ROOT / "examples" / "sphere" / "scene.usda"
    with tempfile.TemporaryDirectory() as tmp, PeakMemory() as mem:
        t0 = time.perf_counter()
        _path, report = simulate_to_layer(scene, Path(tmp) / "fire.usda", progress=False)
        dt = time.perf_counter() - t0
    frames = 96
    parts = ", ".join(f"{k} {v:.1f}s" for k, v in report.seconds.items())
    return {"kernel": "example_simulate", "size": "sphere, 2208 tris, 96 frames", "throughput": frames / dt,
            "unit": "frames/s", "seconds": dt, "peak_mem_mb": mem.peak_mb, "bound_fraction": None,
            "notes": f"whole job incl. reading, writing the layer; {parts}"}


def run(quick: bool = False) -> list[dict]:
    bound = measure_triad_gbs()
    rows = _vdb_rows(64 if quick else 128, bound)
    rows.append(_example_row())
    return rows


if __name__ == "__main__":
    print_rows(run(quick="--quick" in sys.argv))
