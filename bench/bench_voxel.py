"""LBM throughput: D3Q19 BGK at 128³ in MLUPS, as a fraction of the bandwidth bound.

Bound: 152 B per cell update (19 float32 read + 19 written, VALIDATION.md)
against the machine's fused-triad bandwidth measured in the same run.
A third row times the pull streaming alone (19 gathers from the neighbours and
19 stores, no collision, no boundaries): the ceiling that Dr.Jit's gathers put on
any pull-scheme D3Q19 kernel on this backend, against which the fused
stream-collide kernel can be read.

Run: ``.venv/bin/python -m bench.bench_voxel``.
"""
from __future__ import annotations

import time

import numpy as np

from usdfire.backend import dr
from usdfire.backend import Float, UInt32
from usdfire.voxel.lbm import FACES, E, Q, Lattice, LatticeConfig
from bench.common import measure_triad_gbs, peak_memory_mb as _peak_mb

BYTES_PER_UPDATE = 152.0


def _stream_only(n: int):
    """The pull streaming of a periodic n³ D3Q19 lattice, nothing else (one kernel)."""
    size = n ** 3

    def step(f):
        idx = dr.arange(UInt32, size)
        c = (idx // (n * n), (idx // n) % n, idx % n)
        out = []
        for q in range(Q):
            src = [(c[a] + UInt32((n - int(E[q][a])) % n)) % n if E[q][a] else c[a] for a in range(3)]
            out.append(dr.gather(Float, f[q], (src[0] * n + src[1]) * n + src[2]))
        return out

    f = [dr.full(Float, 0.01 * q, size) + dr.arange(Float, size) * 1e-9 for q in range(Q)]
    dr.eval(f)
    return step, f


def _stream_row(n: int, steps: int, gbs: float) -> dict:
    step, f = _stream_only(n)
    for _ in range(2):
        f = step(f)
        dr.eval(f)
    dr.sync_thread()
    t = time.perf_counter()
    for _ in range(steps):
        f = step(f)
        dr.eval(f)
    dr.sync_thread()
    sec = time.perf_counter() - t
    mlups = n ** 3 * steps / sec / 1e6
    return {"kernel": "d3q19 pull streaming only (gather ceiling)", "size": f"{n}^3",
            "throughput": mlups, "unit": "MLUPS", "seconds": sec / steps, "peak_mem_mb": _peak_mb(),
            "bound_fraction": mlups * 1e6 * BYTES_PER_UPDATE / (gbs * 1e9),
            "notes": "19 gathers + 19 stores per cell, no collision: the most a pull kernel can reach"}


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
    rows.append(_stream_row(n, steps, gbs))
    return rows


if __name__ == "__main__":
    import sys

    for r in run(quick="--quick" in sys.argv):
        print(r)
