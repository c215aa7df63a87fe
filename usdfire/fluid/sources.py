"""Emitters → grid: trilinear splatting (the adjoint of trilinear sampling).

An emitter set is N world points with per-point weights; each point spreads its
weight over the 8 nearest samples of a lattice with trilinear weights that sum
to 1 (points beyond a fixed wall are clamped onto the box, so nothing is lost;
periodic wraps). The sums are taken in a fixed order (``numpy.bincount``), so the
result is the same on every run and any thread count.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfire.backend import Array3f, Float, UInt, dr, from_numpy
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


#: the splat sums over the whole lattice when 8 · points · DENSE_SPLAT >= cells, else over the
#: touched cells only (the same bits: the choice is speed only)
DENSE_SPLAT = 4


def to_grid_units(g: FluidGrid, positions: np.ndarray) -> Array3f:
    x = (np.asarray(positions, dtype=np.float64).reshape(-1, 3) - g.lo_array) / g.h
    return Array3f(*(from_numpy(Float, x[:, a]) for a in range(3)))


def splat(g: FluidGrid, X: Array3f, values: list[Float], lattice: int | None) -> list[Float]:
    """Σ_points w(x) · value for each value array, on one lattice (evaluated).

    Deterministic: the 8 corner weights are computed in float32 as before, but the
    sums are taken by ``numpy.bincount`` (float64, in point order) instead of a
    parallel ``scatter_reduce``, whose atomic adds land in a different order on
    every run and thread count and so changed the low bits of the result.
    """
    if dr.width(X[0]) == 0:
        return [dr.zeros(Float, g.n) for _ in values]
    xs = [np.asarray(X[a], dtype=np.float32) for a in range(3)]
    vals = [np.asarray(v, dtype=np.float32) for v in values]
    ax = []
    for a in range(3):
        n = g.shape[a]
        s = xs[a] - np.float32(st.offsets(lattice)[a])
        if g.periodic:
            s = s - np.float32(n) * np.floor(s / np.float32(n))
            i0 = np.clip(np.floor(s).astype(np.int64), 0, n - 1)
            f = np.clip(s - i0.astype(np.float32), 0.0, 1.0).astype(np.float32)
            i1 = np.where(i0 + 1 >= n, 0, i0 + 1)
        else:
            hi = float(n - 1) if a != lattice else float(n) - 1.0
            lo = 0.0 if a != lattice else 1.0   # do not deposit on the wall faces
            if hi < lo:  # a single layer of faces: only the wall itself
                lo = hi = 0.0
            s = np.clip(s, np.float32(lo), np.float32(hi))
            i0 = np.clip(np.floor(s).astype(np.int64), 0, n - 1)
            f = (s - i0.astype(np.float32)).astype(np.float32)
            i1 = np.minimum(i0 + 1, n - 1)
        ax.append((i0, i1, f))
    _, ny, nz = g.shape
    one = np.float32(1.0)
    idx_all, w_all = [], []
    for ci in range(2):
        for cj in range(2):
            for ck in range(2):
                w = ((ax[0][2] if ci else one - ax[0][2]) * (ax[1][2] if cj else one - ax[1][2])
                     * (ax[2][2] if ck else one - ax[2][2]))
                idx_all.append((ax[0][ci] * ny + ax[1][cj]) * nz + ax[2][ck])
                w_all.append(w)
    idx = np.concatenate(idx_all)
    w = np.concatenate(w_all)
    if DENSE_SPLAT * idx.size >= g.n:     # many points: one dense bincount over the lattice is cheapest
        return [from_numpy(Float, np.bincount(idx, weights=(w * np.tile(v, 8)).astype(np.float64),
                                              minlength=g.n)) for v in vals]
    # few points: sum over the touched cells only, then one scatter of distinct indices (no
    # atomics, so deterministic); bincount adds in point order either way: the same bits
    cells, inv = np.unique(idx, return_inverse=True)
    target = from_numpy(UInt, cells)
    out = []
    for v in vals:
        sums = np.bincount(inv, weights=(w * np.tile(v, 8)).astype(np.float64), minlength=cells.size)
        o = dr.zeros(Float, g.n)
        dr.scatter(o, from_numpy(Float, sums), target)
        out.append(o)
    dr.eval(*out)
    return out
