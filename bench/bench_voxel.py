"""LBM throughput: D3Q19 BGK at 128³ in MLUPS, as a fraction of the bandwidth bound.

Bound: 152 B per cell update (19 float32 read + 19 written, VALIDATION.md)
against the machine's fused-triad bandwidth. The bandwidth of these shared
machines drifts by tens of percent within seconds, so each row is timed in
rounds (10 steps each), every round against a triad measured right before it
(:func:`bench.common.interleaved_fraction`); the row's fraction is the median
over the rounds and ``fractions`` lists them all.
A third row times the pull streaming alone (19 gathers from the neighbours and
19 stores, no collision, no boundaries): the ceiling that Dr.Jit's gathers put on
any pull-scheme D3Q19 kernel on this backend, against which the fused
stream-collide kernel can be read.

Run: ``.venv/bin/python -m bench.bench_voxel``.
"""
from __future__ import annotations

import numpy as np

from usdfire.backend import dr
from usdfire.backend import Float, UInt32
from usdfire.voxel.lbm import FACES, E, Q, Lattice, LatticeConfig
from bench.common import TRIAD_N, TriadProbe, interleaved_fraction, peak_memory_mb as _peak_mb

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


def _fraction_row(kernel: str, n: int, steps: int, block, probe: TriadProbe, rounds: int,
                  notes: str) -> dict:
    """Time ``block`` (``steps`` lattice updates) in ``rounds`` rounds, each against a fresh triad."""
    res = interleaved_fraction(block, BYTES_PER_UPDATE * n ** 3 * steps, rounds, probe)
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
    for label, faces, forcing in (("periodic", {f: "periodic" for f in FACES}, False),
                                  ("inlet/outflow+forcing",
                                   {"-x": "inlet", "+x": "outflow", "-y": "inlet", "+y": "inlet",
                                    "-z": "inlet", "+z": "outflow"}, True)):
        lat = Lattice(LatticeConfig((n, n, n), tau=0.6, faces=faces, forcing=forcing))
        lat.inlet_velocity = np.array([0.05, 0, 0])

        def block(lat=lat):
            lat.step(steps)
            dr.sync_thread()
        rows.append(_fraction_row(f"lbm d3q19 bgk ({label})", n, steps, block, probe, rounds,
                                  f"bound {gbs * 1e9 / BYTES_PER_UPDATE / 1e6:.0f} MLUPS at 152 B/update"))
        del lat
    rows.append(_fraction_row("d3q19 pull streaming only (gather ceiling)", n, steps,
                              _stream_block(n, steps), probe, rounds,
                              "19 gathers + 19 stores per cell, no collision: the most a pull kernel "
                              "can reach"))
    return rows


if __name__ == "__main__":
    import sys

    for r in run(quick="--quick" in sys.argv):
        print(r)
