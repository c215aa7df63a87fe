"""LBM throughput: D3Q19 BGK at 128³ in MLUPS, as a fraction of the bandwidth bound.

Bound: 152 B per cell update (19 float32 read + 19 written, docs/validation.md)
against the machine's fused-triad bandwidth. The bandwidth of these shared
machines drifts by tens of percent within seconds, so each row is timed in
rounds (10 steps each), every block against a triad measured right before it;
the kernels take turns within each round
(:func:`bench.common.interleaved_fractions`), so they share the drift and the
same mix of reused buffers. A row's fraction is the median over the rounds and
``fractions`` lists them all.
Rows: the default (incompressible, He-Luo) equilibrium periodic and with
inlet/outflow + forcing, the same two with the standard compressible
equilibrium, and the pull
streaming alone (19 gathers from the neighbours and 19 stores, no collision,
no boundaries): the ceiling that Dr.Jit's gathers put on any pull-scheme
D3Q19 kernel on this backend. Each collision row's notes give its ratio to
that ceiling in the same rounds.

Run: ``.venv/bin/python -m bench.bench_voxel``.
"""
from __future__ import annotations

import numpy as np

from usdfire.backend import dr
from usdfire.backend import Float, UInt32
from usdfire.voxel.lbm import FACES, E, Q, Lattice, LatticeConfig
from bench.common import TRIAD_N, TriadProbe, interleaved_fractions, peak_memory_mb as _peak_mb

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


def _fraction_row(kernel: str, n: int, steps: int, res: dict, rounds: int, notes: str) -> dict:
    """One row from an :func:`bench.common.interleaved_fractions` result (``steps`` updates per block)."""
    sec = res["seconds"] / steps
    return {"kernel": kernel, "size": f"{n}^3", "throughput": n ** 3 / sec / 1e6, "unit": "MLUPS",
            "seconds": sec, "peak_mem_mb": _peak_mb(), "bound_fraction": res["fraction"],
            "fractions": res["fractions"],
            "notes": f"{notes}; median of {rounds} rounds of {steps} steps, each against the triad "
                     f"measured just before it (IQR {res['q25']:.2f}-{res['q75']:.2f}, "
                     f"triad median {res['triad_gbs']:.1f} GB/s)"}


def _stream_block(n: int, steps: int):
    step, f0 = _stream_only(n)
    step = dr.freeze(step)
    state = {"f": f0}

    def block():
        f = state["f"]
        for _ in range(steps):
            f = step(f)
            dr.eval(f)
        dr.sync_thread()
        state["f"] = f
    return block


def run(quick: bool = False) -> list[dict]:
    n = 64 if quick else 128
    steps = 5 if quick else 10
    rounds = 3 if quick else 9
    probe = TriadProbe(16 * 1024 * 1024 if quick else TRIAD_N)
    gbs = probe.gbs(5)
    rows = [{"kernel": "triad a=b+s*c", "size": "16M" if quick else "64M", "throughput": gbs,
             "unit": "GB/s", "seconds": 0.0, "peak_mem_mb": _peak_mb(), "bound_fraction": None,
             "notes": "Dr.Jit fused kernel, best of 5 (each row re-measures it per round)"}]
    periodic = {f: "periodic" for f in FACES}
    inlet = {"-x": "inlet", "+x": "outflow", "-y": "inlet", "+y": "inlet", "-z": "inlet",
             "+z": "outflow"}
    bound = f"bound {gbs * 1e9 / BYTES_PER_UPDATE / 1e6:.0f} MLUPS at 152 B/update"
    cases = {"lbm d3q19 bgk (periodic)": (periodic, False, "incompressible", bound),
             "lbm d3q19 bgk (inlet/outflow+forcing)": (inlet, True, "incompressible", bound),
             "lbm d3q19 bgk (periodic, compressible equilibrium)":
                 (periodic, False, "compressible", bound + "; the standard equilibrium, with 1/rho"),
             "lbm d3q19 bgk (inlet/outflow+forcing, compressible equilibrium)":
                 (inlet, True, "compressible", bound + "; the standard equilibrium, with 1/rho")}
    nbytes = BYTES_PER_UPDATE * n ** 3 * steps
    blocks, notes = {}, {}
    for name, (faces, forcing, model, note) in cases.items():
        lat = Lattice(LatticeConfig((n, n, n), tau=0.6, faces=faces, forcing=forcing,
                                    equilibrium=model))
        lat.inlet_velocity = np.array([0.05, 0, 0])

        def block(lat=lat):
            lat.step(steps)
            dr.sync_thread()
        blocks[name], notes[name] = (block, nbytes), note
    ceiling = "d3q19 pull streaming only (gather ceiling)"
    blocks[ceiling] = (_stream_block(n, steps), nbytes)
    notes[ceiling] = ("19 gathers + 19 stores per cell, no collision: the most a pull kernel can "
                      "reach")
    # all four kernels in turn within each round: same bandwidth drift, same page mix
    results = interleaved_fractions(blocks, rounds, probe)
    for name, res in results.items():
        if name != ceiling:
            notes[name] += (f"; {res['fraction'] / results[ceiling]['fraction']:.2f} of the "
                            f"streaming ceiling in the same rounds")
        rows.append(_fraction_row(name, n, steps, res, rounds, notes[name]))
    return rows


if __name__ == "__main__":
    import sys

    for r in run(quick="--quick" in sys.argv):
        print(r)
