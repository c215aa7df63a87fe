"""A geometric multigrid V-cycle for the pressure Poisson problem, used to precondition CG.

Cell-centred coarsening by 2 on every axis while every size is even and >= 8
(so a 64³ grid has levels 64, 32, 16, 8, 4; a 20×16×12 grid has 2 levels). Restriction sums
the 8 children (× 1/2: the averaging restriction times the (2h/h)² = 4 rescale
of ``A = h²(−∇²)``), prolongation injects the parent value; smoothing is
damped Jacobi (ω = 0.8, ``pre`` sweeps before and the same number after), the
coarsest level is solved exactly by its pseudo-inverse (a dense matrix of at
most :data:`DENSE_MAX` cells, assembled once per grid) or, when larger, gets
``coarse`` damped Jacobi sweeps. With a zero initial guess, symmetric
smoothing, a symmetric coarse solve and R ∝ Pᵀ the cycle is a symmetric
positive operator, as preconditioned CG requires.

A level is ``2·pre + 2`` kernels (7 with the default pre = 2): each damped
sweep is one kernel, and the first one from zero (``ω b / d``) is folded into
the second. The kernels index neighbours by linear offsets and read a resident
inverse diagonal: they are ALU-bound at cache-resident sizes, so fusing more
(residual into restriction, prolongation into the sweep) was measured to be
slower. The hierarchy (levels, inverse diagonals, the dense coarse inverse) is
built once per grid and kept resident (:func:`preconditioner` caches it).
"""
from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np

from usdfire.backend import Float, UInt, dr, from_numpy
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.linsolve import jacobi_sweep, neighbour_indices

OMEGA = 0.8
#: largest coarsest level solved by its dense pseudo-inverse (cells; DENSE_MAX² floats resident)
DENSE_MAX = 512


def levels(g: FluidGrid, min_size: int = 8) -> list[FluidGrid]:
    """The grid hierarchy, finest first."""
    out = [g]
    while all(n % 2 == 0 and n >= min_size for n in out[-1].shape):
        c = out[-1]
        out.append(replace(c, shape=tuple(n // 2 for n in c.shape), h=c.h * 2))
    return out


# --------------------------------------------------------------------------- stencil pieces
def _add(u: UInt, v: int) -> UInt:
    """``u + v`` for a signed Python int (UInt arithmetic takes no negative literals)."""
    return u + v if v >= 0 else u - (-v)


def _inv_diagonal(g: FluidGrid) -> Float:
    """1 / (number of in-domain neighbours) of every cell (evaluated; the Jacobi diagonal)."""
    _, nbrs = neighbour_indices(g)
    d = Float(0.0)
    for _, inside in nbrs:
        d += 1.0 if inside is None else dr.select(inside, 1.0, 0.0)
    out = 1.0 / dr.maximum(d, 1.0)
    dr.eval(out)
    return out


def _sum_neighbours(g: FluidGrid, x: Float) -> Float:
    """Σ over in-domain neighbours of ``x`` (expression)."""
    _, nbrs = neighbour_indices(g)
    acc = Float(0.0)
    for nb, inside in nbrs:
        acc += dr.gather(Float, x, nb) if inside is None else dr.gather(Float, x, nb, inside)
    return acc


def _sweep(g: FluidGrid, x: Float, b: Float, invd: Float) -> Float:
    """One damped Jacobi sweep ``(1−ω) x + ω (b + Σ x_n) / d`` in one kernel (evaluated)."""
    out = dr.fma(1.0 - OMEGA, x, OMEGA * invd * (b + _sum_neighbours(g, x)))
    dr.eval(out)
    return out


def _restrict_residual(fine: FluidGrid, coarse: FluidGrid, x: Float, b: Float, invd: Float) -> Float:
    """Coarse right-hand side 0.5 · Σ children of ``b − A x``, the residual computed
    inline (one kernel; evaluated)."""
    I, J, K = st.coords(coarse)
    nx, ny, nz = fine.shape
    base = st.linear(fine, 2 * I, 2 * J, 2 * K)
    acc = Float(0.0)
    for ci in (0, 1):
        for cj in (0, 1):
            for ck in (0, 1):
                c = base + (ci * ny * nz + cj * nz + ck)
                ijk = (2 * I + ci, 2 * J + cj, 2 * K + ck)
                xc = dr.gather(Float, x, c)
                nsum = Float(0.0)
                for a, (n, stride) in enumerate(((nx, ny * nz), (ny, nz), (nz, 1))):
                    # child ci = 0 has its -1 neighbour outside the parent, ci = 1 its +1 one
                    lo = ijk[a] > 0 if (ci, cj, ck)[a] == 0 else None
                    hi = ijk[a] < n - 1 if (ci, cj, ck)[a] == 1 else None
                    for o, m in ((-stride, lo), (stride, hi)):
                        if m is None:
                            nsum += dr.gather(Float, x, _add(c, o))
                        elif fine.periodic:
                            wrap = o - (n if o > 0 else -n) * stride
                            nsum += dr.gather(Float, x, dr.select(m, _add(c, o), _add(c, wrap)))
                        else:
                            nsum += dr.gather(Float, x, _add(c, o), m)
                acc += dr.gather(Float, b, c) - (xc / dr.gather(Float, invd, c) - nsum)
    out = 0.5 * acc
    dr.eval(out)
    return out


def _prolong_sweep(fine: FluidGrid, coarse: FluidGrid, x: Float, e: Float, b: Float, invd: Float) -> Float:
    """One damped Jacobi sweep of ``y = x + P e`` (P: injection of the parent cell's
    value), the prolongation computed inline for the sample and its neighbours (evaluated)."""
    nx, ny, nz = fine.shape
    _, cny, cnz = coarse.shape
    i, j, k = st.coords(fine)
    idx = dr.arange(UInt, fine.n)
    par = st.linear(coarse, i >> 1, j >> 1, k >> 1)
    y_c = dr.gather(Float, x, idx) + dr.gather(Float, e, par)
    acc = Float(0.0)
    for c, n, stride, cstride in ((i, nx, ny * nz, cny * cnz), (j, ny, nz, cnz), (k, nz, 1, 1)):
        odd = (c & 1) == 1
        for o in (-1, 1):
            inside = (c > 0) if o < 0 else (c < n - 1)
            # the neighbour's parent is the sample's unless the step leaves the parent cell
            leaves = ~odd if o < 0 else odd
            if fine.periodic:
                nb = dr.select(inside, _add(idx, o * stride), _add(idx, -o * (n - 1) * stride))
                pnb = dr.select(leaves, dr.select(inside, _add(par, o * cstride), _add(par, -o * (n // 2 - 1) * cstride)), par)
                acc += dr.gather(Float, x, nb) + dr.gather(Float, e, pnb)
            else:
                nb = _add(idx, o * stride)
                pnb = dr.select(leaves, _add(par, o * cstride), par)
                acc += dr.select(inside, dr.gather(Float, x, nb, inside) + dr.gather(Float, e, pnb, inside), 0.0)
    out = dr.fma(1.0 - OMEGA, y_c, OMEGA * invd * (dr.gather(Float, b, idx) + acc))
    dr.eval(out)
    return out


def _smooth(g: FluidGrid, x: Float, b: Float, sweeps: int) -> Float:
    for _ in range(sweeps):
        x = (1.0 - OMEGA) * x + OMEGA * jacobi_sweep(g, x, b)
        dr.eval(x)
    return x


# --------------------------------------------------------------------------- coarsest level
def coarse_matrix(g: FluidGrid) -> np.ndarray:
    """The dense ``A = Σ_neighbours (x − x_n)`` of a (small) grid, float64, same rules as the kernels."""
    nx, ny, nz = g.shape
    idx = np.arange(g.n).reshape(g.shape)
    A = np.zeros((g.n, g.n))
    for a in range(3):
        for o in (-1, 1):
            if g.periodic:
                nb = np.roll(idx, -o, axis=a)
                src, dst = idx.ravel(), nb.ravel()
            else:
                sl_src = [slice(None)] * 3
                sl_dst = [slice(None)] * 3
                n = g.shape[a]
                sl_src[a] = slice(max(0, -o), n - max(0, o))
                sl_dst[a] = slice(max(0, o), n - max(0, -o))
                src, dst = idx[tuple(sl_src)].ravel(), idx[tuple(sl_dst)].ravel()
            np.add.at(A, (src, src), 1.0)
            np.add.at(A, (src, dst), -1.0)
    return A


@dr.syntax
def _dense_apply(M: Float, b: Float, n: int) -> Float:
    """``M b`` for a dense row-major n×n ``M``: one thread per row, sequential sum (deterministic)."""
    row = dr.arange(UInt, n) * n
    j = dr.zeros(UInt, n)
    acc = dr.zeros(Float, n)
    while j < n:
        acc += dr.gather(Float, M, row + j) * dr.gather(Float, b, j)
        j += 1
    return acc


# --------------------------------------------------------------------------- the cycle
class VCycle:
    """``M(r) ≈ A⁻¹ r``: the resident hierarchy of one grid and its V-cycle."""

    def __init__(self, g: FluidGrid, pre: int = 2, coarse: int = 24):
        grids = levels(g)
        # the first level small enough for the dense solve ends the hierarchy: fewer, tiny
        # kernels cost more in launches than the dense product does
        last = next((i for i, lv in enumerate(grids) if lv.n <= DENSE_MAX), len(grids) - 1)
        self.grids = grids[:max(last, 1) + 1]
        self.pre, self.coarse = pre, coarse
        self.invd = [_inv_diagonal(lv) for lv in self.grids]
        last = self.grids[-1]
        self.dense = None
        if last.n <= DENSE_MAX:
            self.dense = from_numpy(Float, np.linalg.pinv(coarse_matrix(last), hermitian=True))
            dr.eval(self.dense)

    def _coarsest(self, b: Float) -> Float:
        g = self.grids[-1]
        if self.dense is not None:
            z = _dense_apply(self.dense, b, g.n)
            dr.eval(z)
            return z
        x = OMEGA * self.invd[-1] * b         # the first sweep from 0
        for _ in range(self.coarse - 1):
            x = _sweep(g, x, b, self.invd[-1])
        return x

    def __call__(self, r: Float, level: int = 0) -> Float:
        grids = self.grids
        if level == len(grids) - 1:
            return self._coarsest(r)
        g, gc, invd = grids[level], grids[level + 1], self.invd[level]
        x = OMEGA * invd * r                  # the first sweep from 0 (fused into the next kernel)
        for _ in range(self.pre - 1):
            x = _sweep(g, x, r, invd)
        if self.pre == 1:
            dr.eval(x)
        ec = self(_restrict_residual(g, gc, x, r, invd), level + 1)
        if self.pre == 0:               # no smoothing: the correction alone, P e
            i, j, k = st.coords(g)
            x = dr.gather(Float, ec, st.linear(gc, i >> 1, j >> 1, k >> 1))
            dr.eval(x)
            return x
        x = _prolong_sweep(g, gc, x, ec, r, invd)
        for _ in range(self.pre - 1):
            x = _sweep(g, x, r, invd)
        return x


@lru_cache(maxsize=8)
def _cached(g: FluidGrid, pre: int, coarse: int) -> VCycle:
    return VCycle(g, pre, coarse)


def vcycle(grids: list[FluidGrid], b: Float, pre: int = 2, coarse: int = 24, level: int = 0) -> Float:
    """One V-cycle for ``neg_laplacian(x) = b`` from x = 0 on the hierarchy of ``grids[0]``."""
    return _cached(grids[0], pre, coarse)(b, level)


def preconditioner(g: FluidGrid, pre: int = 2, coarse: int = 24):
    """``M(r) ≈ A⁻¹ r`` for :func:`usdfire.fluid.linsolve.cg`, or None when g cannot coarsen."""
    if len(levels(g)) < 2:
        return None
    return _cached(g, pre, coarse)
