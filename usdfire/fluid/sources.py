"""Emitters → grid: trilinear splatting (the adjoint of trilinear sampling).

An emitter set is N world points with per-point weights; each point spreads its
weight over the 8 nearest samples of a lattice with trilinear weights that sum
to 1 (points beyond a fixed wall are clamped onto the box, so nothing is lost;
periodic wraps). One ``scatter_reduce`` kernel per lattice field.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfire.backend import Array3f, Float, Int, UInt, dr
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid


@dataclass
class Emitters:
    """What the fire injects at one instant (numpy, world space).

    ``heat`` is in K · stage units³ / s (a point raises the temperature of one
    cell of volume h³ by heat/h³ per second), ``smoke`` in density · stage
    units³ / s, ``velocity`` in stage units / s (the gas velocity the flames
    impose where they are).
    """

    positions: np.ndarray   #: (N, 3)
    heat: np.ndarray        #: (N,)
    smoke: np.ndarray       #: (N,)
    velocity: np.ndarray    #: (N, 3)

    @classmethod
    def from_tuple(cls, t) -> "Emitters":
        pos, heat, smoke, vel = (np.asarray(a, dtype=np.float64) for a in t)
        pos = pos.reshape(-1, 3)
        n = pos.shape[0]
        heat = np.broadcast_to(heat.reshape(-1) if heat.size != 1 else heat.reshape(()), (n,))
        smoke = np.broadcast_to(smoke.reshape(-1) if smoke.size != 1 else smoke.reshape(()), (n,))
        vel = np.broadcast_to(vel.reshape(-1, 3) if vel.size != 3 else vel.reshape(3), (n, 3))
        for name, a in (("positions", pos), ("heat", heat), ("smoke", smoke), ("velocity", vel)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"fluid emitters: non-finite values in {name}")
        return cls(pos, np.array(heat), np.array(smoke), np.array(vel))

    @property
    def count(self) -> int:
        return int(self.positions.shape[0])


def to_grid_units(g: FluidGrid, positions: np.ndarray) -> Array3f:
    x = (np.asarray(positions, dtype=np.float64).reshape(-1, 3) - g.lo_array) / g.h
    return Array3f(*(Float(x[:, a].astype(np.float32)) for a in range(3)))


def splat(g: FluidGrid, X: Array3f, values: list[Float], lattice: int | None) -> list[Float]:
    """Σ_points w(x) · value for each value array, on one lattice (evaluated)."""
    outs = [dr.zeros(Float, g.n) for _ in values]
    if dr.width(X[0]) == 0:
        return outs
    ax = []
    for a in range(3):
        n = g.shape[a]
        s = X[a] - st.offsets(lattice)[a]
        if g.periodic:
            s = s - n * dr.floor(s / n)
            i0 = dr.clip(Int(dr.floor(s)), 0, n - 1)
            f = dr.clip(s - Float(i0), 0.0, 1.0)
            i1 = dr.select(i0 + 1 >= n, 0, i0 + 1)
        else:
            hi = float(n - 1) if a != lattice else float(n) - 1.0
            lo = 0.0 if a != lattice else 1.0   # do not deposit on the wall faces
            if hi < lo:  # a single layer of faces: only the wall itself
                lo = hi = 0.0
            s = dr.clip(s, lo, hi)
            i0 = dr.clip(Int(dr.floor(s)), 0, n - 1)
            f = s - Float(i0)
            i1 = dr.minimum(i0 + 1, n - 1)
        ax.append((i0, i1, f))
    _, ny, nz = g.shape
    for ci in range(2):
        for cj in range(2):
            for ck in range(2):
                w = ((ax[0][2] if ci else 1.0 - ax[0][2]) * (ax[1][2] if cj else 1.0 - ax[1][2])
                     * (ax[2][2] if ck else 1.0 - ax[2][2]))
                idx = UInt((ax[0][ci] * ny + ax[1][cj]) * nz + ax[2][ck])
                for o, v in zip(outs, values):
                    dr.scatter_reduce(dr.ReduceOp.Add, o, w * v, idx)
    dr.eval(*outs)
    return outs
