"""A geometric multigrid V-cycle for the pressure Poisson problem, used to precondition CG.

Cell-centred coarsening by 2 on every axis while every size is even and >= 8
(so a 64³ grid has levels 64, 32, 16, 8, 4; a 20×16×12 grid has 2 levels). Restriction sums
the 8 children (× 1/2: the averaging restriction times the (2h/h)² = 4 rescale
of ``A = h²(−∇²)``), prolongation injects the parent value; smoothing is
damped Jacobi (ω = 0.8, ``pre`` sweeps before and the same number after), the
coarsest level gets ``coarse`` damped Jacobi sweeps. With a zero initial guess,
symmetric smoothing and R ∝ Pᵀ the cycle is a symmetric positive operator, as
preconditioned CG requires.
"""
from __future__ import annotations

from dataclasses import replace

from usdfire.backend import Float, UInt, dr
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.linsolve import jacobi_sweep, neg_laplacian

OMEGA = 0.8


def levels(g: FluidGrid, min_size: int = 8) -> list[FluidGrid]:
    """The grid hierarchy, finest first."""
    out = [g]
    while all(n % 2 == 0 and n >= min_size for n in out[-1].shape):
        c = out[-1]
        out.append(replace(c, shape=tuple(n // 2 for n in c.shape), h=c.h * 2))
    return out


def restrict(fine: FluidGrid, coarse: FluidGrid, r: Float) -> Float:
    """Coarse right-hand side 0.5 · Σ children (evaluated)."""
    I, J, K = st.coords(coarse)
    acc = Float(0.0)
    for a in (0, 1):
        for b in (0, 1):
            for c in (0, 1):
                acc += dr.gather(Float, r, st.linear(fine, 2 * I + a, 2 * J + b, 2 * K + c))
    out = 0.5 * acc
    dr.eval(out)
    return out


def prolong_add(fine: FluidGrid, coarse: FluidGrid, x: Float, e: Float) -> Float:
    """``x + P e`` with P = injection of the parent cell's value (evaluated)."""
    i, j, k = st.coords(fine)
    out = x + dr.gather(Float, e, st.linear(coarse, i // 2, j // 2, k // 2))
    dr.eval(out)
    return out


def _smooth(g: FluidGrid, x: Float, b: Float, sweeps: int) -> Float:
    for _ in range(sweeps):
        x = (1.0 - OMEGA) * x + OMEGA * jacobi_sweep(g, x, b)
        dr.eval(x)
    return x


def vcycle(grids: list[FluidGrid], b: Float, pre: int = 2, coarse: int = 24, level: int = 0) -> Float:
    """One V-cycle for ``neg_laplacian(x) = b`` from x = 0."""
    g = grids[level]
    if level == len(grids) - 1:
        return _smooth(g, dr.zeros(Float, g.n), b, coarse)
    x = _smooth(g, dr.zeros(Float, g.n), b, pre)
    r = b - neg_laplacian(g, x, None)
    dr.eval(r)
    ec = vcycle(grids, restrict(g, grids[level + 1], r), pre, coarse, level + 1)
    x = prolong_add(g, grids[level + 1], x, ec)
    return _smooth(g, x, b, pre)


def preconditioner(g: FluidGrid, pre: int = 2, coarse: int = 24):
    """``M(r) ≈ A⁻¹ r`` for :func:`usdfire.fluid.linsolve.cg`, or None when g cannot coarsen."""
    grids = levels(g)
    if len(grids) < 2:
        return None

    def apply(r: Float) -> Float:
        z = vcycle(grids, r, pre, coarse)
        return z
    return apply
