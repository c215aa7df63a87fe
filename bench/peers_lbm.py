"""D3Q19 BGK step: usdfire.voxel.lbm vs lbmpy (pystencils-generated C, OpenMP), side by side.

Same problem on both sides: an n³ fully periodic box, BGK (lbmpy: SRT)
with τ = 0.6, float32 populations, pull streaming with two lattices, fluid at
rest (the cost of a BGK step does not depend on the data). Throughput in
MLUPS (million lattice-cell updates per second); the bound is 152 B per cell
update (19 reads + 19 writes of float32, docs/validation.md) over
the run's triad bandwidth. usdfire also reads a 4-byte link mask per cell
(not counted, as in the 152 B figure). lbmpy's ``LatticeBoltzmannStep`` adds
a ghost-layer copy per step for periodicity (part of its idiomatic step, so
it is in its time).
"""
from __future__ import annotations

import time
import warnings

from bench.common import PeakMemory, dr_sync, timeit_stats

TAU = 0.6
BYTES_PER_CELL = 152
STEPS = 10     #: lattice steps per timed call


def _ours(n: int):
    from usdfire.voxel.lbm import Lattice, LatticeConfig
    # the standard (compressible) equilibrium, as lbmpy's compressible=True below
    lat = Lattice(LatticeConfig((n, n, n), tau=TAU, equilibrium="compressible"))

    def fn():
        lat.step(STEPS)
        dr_sync()
    return fn


def _lbmpy(n: int):
    warnings.filterwarnings("ignore")
    import pystencils as ps
    from lbmpy import LBMConfig, LBMOptimisation, LBStencil, Method, Stencil
    from lbmpy.lbstep import LatticeBoltzmannStep
    from usdfire.backend import BACKEND
    cfg = LBMConfig(stencil=LBStencil(Stencil.D3Q19), method=Method.SRT, relaxation_rate=1.0 / TAU,
                    streaming_pattern="pull", compressible=True)
    kc = ps.CreateKernelConfig(data_type="float32", default_number_float="float32",
                               cpu_openmp=len(__import__("os").sched_getaffinity(0)))
    step = LatticeBoltzmannStep(domain_size=(n, n, n), lbm_config=cfg,
                                lbm_optimisation=LBMOptimisation(cse_global=True),
                                config=kc, periodicity=(True, True, True))
    _ = BACKEND  # lbmpy runs on the CPU here in every case (its GPU target needs cupy)

    def fn():
        step.run(STEPS)
    return fn


def run(quick: bool = False) -> list[dict]:
    rows = []
    for n in ([64] if quick else [64, 128]):
        for tool, make in (("usdfire", _ours), ("lbmpy", _lbmpy)):
            t0 = time.perf_counter()
            try:
                with PeakMemory() as pm:
                    fn = make(n)
                    setup = time.perf_counter() - t0
                    st = timeit_stats(fn, warmup=1, repeat=3 if quick else 5)
            except Exception as exc:  # a peer that fails is a failed row, the others still run
                rows.append({"kernel": "D3Q19 BGK step", "size": f"{n}^3", "throughput": None,
                             "unit": "MLUPS", "tool": tool, "group": "lbm-step", "status": "failed",
                             "notes": f"{type(exc).__name__}: {str(exc)[:200]}"})
                continue
            mlups = n ** 3 * STEPS / st["median"] / 1e6
            rows.append({
                "kernel": "D3Q19 BGK step", "size": f"{n}^3", "throughput": mlups, "unit": "MLUPS",
                "seconds": st["median"] / STEPS, "spread": st["spread"], "repeat": len(st["times"]),
                "peak_mem_mb": pm.delta_mb, "bound_fraction": None, "bytes_per_unit": BYTES_PER_CELL,
                "tool": tool, "group": "lbm-step",
                "notes": f"seconds per step; {STEPS} steps per call; setup {setup:.1f}s"
                + ("; float32, OpenMP, periodic ghost-layer sync" if tool == "lbmpy" else "; frozen fused kernel"),
            })
    return rows


if __name__ == "__main__":
    import argparse

    from bench.common import print_rows
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    print_rows(run(quick=ap.parse_args().quick))
