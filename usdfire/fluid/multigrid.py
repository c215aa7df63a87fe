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

from usdfire.backend import Float, Int, UInt, dr
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.linsolve import jacobi_sweep

OMEGA = 0.8
#: largest coarsest level solved by its dense pseudo-inverse (cells; DENSE_MAX² floats resident)
DENSE_MAX = 1024


def levels(g: FluidGrid, min_size: int = 8) -> list[FluidGrid]:
    """The grid hierarchy, finest first."""
    out = [g]
    while all(n % 2 == 0 and n >= min_size for n in out[-1].shape):
        c = out[-1]
        out.append(replace(c, shape=tuple(n // 2 for n in c.shape), h=c.h * 2))
    return out


# --------------------------------------------------------------------------- stencil pieces
def _neighbour_indices(g: FluidGrid):
    """Storage index of every sample and its 6 face neighbours as ``(index, inside)``:
    linear offsets (±1, ±nz, ±ny·nz) with the in-domain mask (None where every
    neighbour counts: periodic, wrapped). Cheaper than rebuilding each
    neighbour's (i, j, k) — these kernels are ALU-bound at cache-resident sizes."""
    nx, ny, nz = g.shape
    idx = dr.arange(UInt, g.n)
    i, j, k = st.coords(g)
    out = []
    for a, (c, n, stride) in enumerate(((i, nx, ny * nz), (j, ny, nz), (k, nz, 1))):
        lo, hi = c > 0, c < n - 1
        if g.periodic:
            out.append((dr.select(lo, idx - stride, idx + (n - 1) * stride), None))
            out.append((dr.select(hi, idx + stride, idx - (n - 1) * stride), None))
        else:
            out.append((dr.select(lo, idx - stride, idx), lo))
            out.append((dr.select(hi, idx + stride, idx), hi))
    return idx, out


def _inv_diagonal(g: FluidGrid) -> Float:
    """1 / (number of in-domain neighbours) of every cell (evaluated; the Jacobi diagonal)."""
    _, nbrs = _neighbour_indices(g)
    d = Float(0.0)
    for _, inside in nbrs:
        d += 1.0 if inside is None else dr.select(inside, 1.0, 0.0)
    out = 1.0 / dr.maximum(d, 1.0)
    dr.eval(out)
    return out


def _sum_neighbours(g: FluidGrid, x: Float) -> Float:
    """Σ over in-domain neighbours of ``x`` (expression)."""
    _, nbrs = _neighbour_indices(g)
    acc = Float(0.0)
    for nb, inside in nbrs:
        acc += dr.gather(Float, x, nb) if inside is None else dr.gather(Float, x, nb, inside)
    return acc


def _sweep(g: FluidGrid, x: Float, b: Float, invd: Float) -> Float:
    """One damped Jacobi sweep ``(1−ω) x + ω (b + Σ x_n) / d`` in one kernel (evaluated)."""
    out = dr.fma(1.0 - OMEGA, x, OMEGA * invd * (b + _sum_neighbours(g, x)))
    dr.eval(out)
    return out


def _residual(g: FluidGrid, x: Float, b: Float, invd: Float) -> Float:
    """``b − A x`` with ``A x = d x − Σ x_n`` (evaluated)."""
    out = b - (x / invd - _sum_neighbours(g, x))
    dr.eval(out)
    return out


def _restrict(fine: FluidGrid, coarse: FluidGrid, r: Float) -> Float:
    """Coarse right-hand side 0.5 · Σ children (evaluated)."""
    I, J, K = st.coords(coarse)
    base = st.linear(fine, 2 * I, 2 * J, 2 * K)
    _, ny, nz = fine.shape
    acc = Float(0.0)
    for off in (0, 1, nz, nz + 1, ny * nz, ny * nz + 1, ny * nz + nz, ny * nz + nz + 1):
        acc += dr.gather(Float, r, base + off)
    out = 0.5 * acc
    dr.eval(out)
    return out


def _prolong_add(fine: FluidGrid, coarse: FluidGrid, x: Float, e: Float) -> Float:
    """``x + P e`` with P = injection of the parent cell's value (evaluated)."""
    i, j, k = st.coords(fine)
    out = x + dr.gather(Float, e, st.linear(coarse, i >> 1, j >> 1, k >> 1))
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
        self.grids = levels(g)
        self.pre, self.coarse = pre, coarse
        self.invd = [_inv_diagonal(lv) for lv in self.grids]
        last = self.grids[-1]
        self.dense = None
        if last.n <= DENSE_MAX:
            self.dense = Float(np.linalg.pinv(coarse_matrix(last), hermitian=True).astype(np.float32).ravel())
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
        ec = self(_restrict(g, gc, _residual(g, x, r, invd)), level + 1)
        x = _prolong_add(g, gc, x, ec)
        for _ in range(self.pre):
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
