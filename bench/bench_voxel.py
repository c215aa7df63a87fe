"""LBM throughput: D3Q19 BGK at 128³ in MLUPS, as a fraction of the bandwidth bound.

Bound: 152 B per cell update (19 float32 read + 19 written, VALIDATION.md)
against the machine's fused-triad bandwidth measured in the same run.
Run: ``.venv/bin/python -m bench.bench_voxel``.
"""
from __future__ import annotations

import time

import numpy as np

from usdfire.backend import dr
from usdfire.voxel.lbm import FACES, Lattice, LatticeConfig
from bench.common import measure_triad_gbs, peak_memory_mb as _peak_mb

BYTES_PER_UPDATE = 152.0


def run(quick: bool = False) -> list[dict]:
    n = 64 if quick else 128
    steps = 5 if quick else 20
    gbs = measure_triad_gbs(16 * 1024 * 1024 if quick else 64 * 1024 * 1024)
    rows = [{"kernel": "triad a=b+s*c", "size": "16M" if quick else "64M", "throughput": gbs,
             "unit": "GB/s", "seconds": 0.0, "peak_mem_mb": _peak_mb(), "bound_fraction": None,
             "notes": "Dr.Jit fused kernel, best of 5"}]
    for label, faces, forcing in (("periodic", {f: "periodic" for f in FACES}, False),
                                  ("inlet/outflow+forcing",
                                   {"-x": "inlet", "+x": "outflow", "-y": "inlet", "+y": "inlet",
                                    "-z": "inlet", "+z": "outflow"}, True)):
        lat = Lattice(LatticeConfig((n, n, n), tau=0.6, faces=faces, forcing=forcing))
        lat.inlet_velocity = np.array([0.05, 0, 0])
        lat.step(2)                                   # warm-up: trace, compile, record
        dr.sync_thread()
        t = time.perf_counter()
        lat.step(steps)
        dr.sync_thread()
        sec = time.perf_counter() - t
        mlups = n ** 3 * steps / sec / 1e6
        frac = mlups * 1e6 * BYTES_PER_UPDATE / (gbs * 1e9)
        rows.append({"kernel": f"lbm d3q19 bgk ({label})", "size": f"{n}^3", "throughput": mlups,
                     "unit": "MLUPS", "seconds": sec / steps, "peak_mem_mb": _peak_mb(),
                     "bound_fraction": frac,
                     "notes": f"{steps} steps; bound {gbs * 1e9 / BYTES_PER_UPDATE / 1e6:.0f} MLUPS "
                              f"at 152 B/update"})
    return rows


if __name__ == "__main__":
    import sys

    for r in run(quick="--quick" in sys.argv):
        print(r)
