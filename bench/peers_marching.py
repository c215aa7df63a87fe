"""Flame isosurface extraction: field evaluation + marching cubes, usdfire's path vs plain numpy.

There is no marching-cubes code of ours: the flame surface path is "evaluate
the implicit field on a grid (Dr.Jit), then ``skimage.measure.marching_cubes``".
So the comparison is honest about what differs:

* ``marching cubes alone``: scikit-image on the same field both times (one
  row, the shared cost — usdfire adds nothing to it);
* ``field + marching cubes``: the charged-rod field of ``FLAMES`` straight
  vertical flames, I(x) = Σ F(E_s), E = asinh(z/r) − asinh((z − d)/r),
  F(E) = v(e^E − 1)/(e^v − 1) (docs/validation.md), on an n³ grid,
  evaluated by Dr.Jit (``usdfire.backend``) for usdfire and by vectorised numpy
  for the peer, then the I = v isosurface by scikit-image. The two fields agree
  to float32 round-off (checked; the max difference is in the notes).
"""
from __future__ import annotations

import time

import numpy as np

from bench.common import PeakMemory, dr_sync, timeit_stats

FLAMES = 24
ISO = 4.0          #: v, the isovalue (F(v) = v)
R_MIN = 1e-4       #: radial floor so the rod axis is finite


def _flames(seed: int = 3):
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.2, 0.8, size=(FLAMES, 2))      # (x, z) of each root, y up
    d = rng.uniform(0.2, 0.5, size=FLAMES)               # flame length
    y0 = np.full(FLAMES, 0.1)
    return base, y0, d


def _axes(n: int):
    return (np.arange(n, dtype=np.float32) + 0.5) / n


def field_numpy(n: int) -> np.ndarray:
    """(n, n, n) float32 field, numpy (one flame at a time over the whole grid)."""
    base, y0, d = _flames()
    x = _axes(n)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    I = np.zeros((n, n, n), np.float32)
    c = np.float32(ISO / np.expm1(ISO))
    for s in range(FLAMES):
        r = np.maximum(np.hypot(X - base[s, 0], Z - base[s, 1]), R_MIN).astype(np.float32)
        z = (Y - y0[s]).astype(np.float32)
        E = np.arcsinh(z / r) - np.arcsinh((z - np.float32(d[s])) / r)
        I += c * np.expm1(E)
    return I


def field_drjit(n: int) -> np.ndarray:
    """The same field in one Dr.Jit kernel over the grid (loop over flames unrolled in the trace)."""
    from usdfire.backend import Float, UInt, dr
    base, y0, d = _flames()
    idx = dr.arange(UInt, n ** 3)
    k = idx % n
    t = idx // n
    j, i = t % n, t // n
    inv = 1.0 / n
    X, Y, Z = (Float(i) + 0.5) * inv, (Float(j) + 0.5) * inv, (Float(k) + 0.5) * inv
    c = float(ISO / np.expm1(ISO))
    acc = Float(0.0)
    for s in range(FLAMES):
        dx, dz = X - float(base[s, 0]), Z - float(base[s, 1])
        r = dr.maximum(dr.sqrt(dx * dx + dz * dz), R_MIN)
        z = Y - float(y0[s])
        E = dr.asinh(z / r) - dr.asinh((z - float(d[s])) / r)
        acc += c * (dr.exp(E) - 1.0)
    dr.eval(acc)
    dr_sync()
    return np.asarray(acc).reshape(n, n, n)


def _mc(field: np.ndarray):
    from skimage.measure import marching_cubes
    return marching_cubes(field, level=ISO, spacing=(1.0 / field.shape[0],) * 3)


def run(quick: bool = False) -> list[dict]:
    rows = []
    for n in ([96] if quick else [128, 192]):
        rep = 3 if quick else 5
        ref = field_numpy(n)
        ours = field_drjit(n)
        diff = float(np.max(np.abs(ref - ours)) / max(1.0, float(np.max(np.abs(ref)))))
        verts, faces, _, _ = _mc(ours)
        # marching cubes alone (shared by both paths)
        with PeakMemory() as pm:
            st = timeit_stats(lambda: _mc(ours), warmup=1, repeat=rep)
        rows.append({"kernel": "marching cubes (scikit-image)", "size": f"{n}^3",
                     "throughput": n ** 3 / st["median"] / 1e6, "unit": "Mvoxel/s", "seconds": st["median"],
                     "spread": st["spread"], "peak_mem_mb": pm.delta_mb, "bound_fraction": None,
                     "tool": "usdfire", "group": "marching-cubes-alone",
                     "notes": f"{len(faces)} triangles; usdfire calls scikit-image, so this is the peer too"})
        rows.append(dict(rows[-1], tool="scikit-image", notes="same call: ratio 1 by construction "
                         "(timed separately to show the noise)"))
        st2 = timeit_stats(lambda: _mc(ours), warmup=0, repeat=rep)
        rows[-1].update(seconds=st2["median"], spread=st2["spread"], throughput=n ** 3 / st2["median"] / 1e6)
        for tool, fn in (("usdfire", field_drjit), ("numpy+scikit-image", field_numpy)):
            with PeakMemory() as pm:
                st = timeit_stats(lambda: _mc(fn(n)), warmup=1, repeat=rep)
            rows.append({"kernel": f"flame field ({FLAMES} rods) + marching cubes", "size": f"{n}^3",
                         "throughput": n ** 3 / st["median"] / 1e6, "unit": "Mvoxel/s",
                         "seconds": st["median"], "spread": st["spread"], "peak_mem_mb": pm.delta_mb,
                         "bound_fraction": None, "tool": tool, "group": "field+marching-cubes",
                         "notes": ("Dr.Jit field, " if tool == "usdfire" else "numpy field, ")
                         + f"max rel. field diff {diff:.1e}"})
    return rows


if __name__ == "__main__":
    import argparse

    from bench.common import print_rows
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    print_rows(run(quick=ap.parse_args().quick))
