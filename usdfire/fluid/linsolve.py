"""The discrete Laplacian on the MAC grid and a conjugate-gradient solver.

``neg_laplacian(g, x, lattice)`` returns ``A x = h² (−∇²x)`` (no 1/h²; a
7-point stencil ``Σ_neighbours (x − x_n)``), symmetric positive
(semi-)definite, with the boundary rules of :mod:`usdfire.fluid.stencil`:

* cell-centred fields, fixed walls: zero normal gradient (a missing neighbour
  contributes nothing) — singular with the constants as null space, like the
  periodic case;
* a velocity component on its own axis, fixed walls: the wall faces are
  Dirichlet 0 (the caller keeps those rows as identity), other axes
  zero-gradient (free slip).

:func:`cg` is plain conjugate gradients in float32 on the device. It stops when
``‖r‖₂ ≤ tol · ‖b‖₂`` (checked every ``check_every`` iterations, one host
read each) or after ``max_iter``; for singular (pure Neumann / periodic)
systems ``remove_mean`` keeps the right-hand side and the result orthogonal
to the constants.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from usdfire.backend import Float, UInt, dr
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid


def _neighbours(g: FluidGrid, x: Float, lattice: int | None):
    """The 6 face neighbours of every sample: yields ``(x_n, inside)``.

    ``inside`` is the mask of samples whose neighbour lies in the domain, or
    ``None`` where every neighbour counts: periodic grids, and the face axis of
    a velocity component, where a fetch beyond the wall reads the wall's zero
    normal velocity (Dirichlet; :mod:`usdfire.fluid.stencil`).
    """
    i, j, k = st.coords(g)
    ijk = [i, j, k]
    for a in range(3):
        for o in (-1, 1):
            q = list(ijk)
            q[a] = ijk[a] + o
            xn = st.fetch(g, x, lattice, *q)
            if g.periodic or a == lattice:
                yield xn, None
            else:
                yield xn, (ijk[a] + o >= 0) & (ijk[a] + o < g.shape[a])


def neighbour_indices(g: FluidGrid):
    """Storage index of every cell and its 6 face neighbours as ``(index, inside)``, cell-centred:
    linear offsets (±1, ±nz, ±ny·nz) with the in-domain mask (None where every
    neighbour counts: periodic, wrapped). Fewer instructions than rebuilding each
    neighbour's (i, j, k): these stencils are ALU-bound at cache-resident sizes."""
    nx, ny, nz = g.shape
    idx = dr.arange(UInt, g.n)
    i, j, k = st.coords(g)
    out = []
    for c, n, stride in ((i, nx, ny * nz), (j, ny, nz), (k, nz, 1)):
        lo, hi = c > 0, c < n - 1
        if g.periodic:
            out.append((dr.select(lo, idx - stride, idx + (n - 1) * stride), None))
            out.append((dr.select(hi, idx + stride, idx - (n - 1) * stride), None))
        else:
            out.append((dr.select(lo, idx - stride, idx), lo))
            out.append((dr.select(hi, idx + stride, idx), hi))
    return idx, out


def neg_laplacian(g: FluidGrid, x: Float, lattice: int | None) -> Float:
    """``Σ_neighbours (x − x_n)`` on a lattice (expression; ``x`` must be evaluated)."""
    if lattice is None:         # cell-centred: d·x − Σ in-domain x_n, by linear offsets
        idx, nbrs = neighbour_indices(g)
        d = Float(0.0)
        s = Float(0.0)
        for nb, inside in nbrs:
            if inside is None:
                d += 1.0
                s += dr.gather(Float, x, nb)
            else:
                d += dr.select(inside, 1.0, 0.0)
                s += dr.gather(Float, x, nb, inside)
        return dr.fma(d, dr.gather(Float, x, idx), -s)
    acc = Float(0.0)
    for xn, inside in _neighbours(g, x, lattice):
        # zero normal gradient: a neighbour beyond the wall is the sample itself
        acc += x - xn if inside is None else dr.select(inside, x - xn, 0.0)
    return acc


@dataclass
class SolveStats:
    iterations: int
    residual: float      #: final ‖r‖ / ‖b‖ (0 when b = 0)


def _dot(a: Float, b: Float) -> Float:
    return dr.sum(a * b)


def _eval_with_dot(v: Float, w: Float) -> Float:
    """Evaluate ``v`` and the products ``v·w`` in one kernel; return ``Σ v·w`` (width 1, on the device)."""
    prod = v * w
    dr.eval(v, prod)
    return dr.sum(prod)


def cg(apply: Callable[[Float], Float], b: Float, x0: Float | None = None, *, tol: float = 1e-5,
       max_iter: int = 1000, remove_mean: bool = False, check_every: int | None = None,
       precond: Callable[[Float], Float] | None = None) -> tuple[Float, SolveStats]:
    """Solve ``apply(x) = b`` for SPD (or consistent PSD) ``apply`` by (preconditioned) CG.

    ``precond(r) ≈ apply⁻¹ r`` must be symmetric positive (e.g. a multigrid V-cycle).
    The scalars α, β, r·z stay on the device; the residual is read back to the
    host (a sync) every ``check_every`` iterations only (default 8 plain, 2
    preconditioned, whose solves take ~5–25 iterations), and never when
    ``tol = 0`` (a fixed iteration count). An iteration is 3 kernels plus 2
    reductions (plain) or those plus the preconditioner's: each dot product's
    products are written by the kernel that computes its left factor.

    ``remove_mean``: for the singular (pure Neumann / periodic) systems, whose
    null space is the constants: ``b`` and the first residual are made zero-mean,
    and so is the returned ``x``. A constant in the preconditioned residual
    changes neither ``r·z`` (``r`` is zero-mean) nor ``A p``, so it only moves
    ``x`` by a constant, removed once at the end.
    """
    n = dr.width(b)
    if check_every is None:
        check_every = 2 if precond is not None else 8
    check_every = max(1, int(check_every))
    if remove_mean:
        b = b - dr.mean(b)
    b = Float(b)
    bnorm2 = float(_eval_with_dot(b, b)[0])
    if bnorm2 == 0.0:
        return dr.zeros(Float, n), SolveStats(0, 0.0)
    x = dr.zeros(Float, n) if x0 is None else Float(x0)
    r = b - apply(x)
    if remove_mean:
        r = r - dr.mean(r)
    dr.eval(r)
    z = r if precond is None else precond(r)
    if precond is None:
        rz = _eval_with_dot(r, r)
    else:
        rz = _dot(r, z)
    p = z
    target = (tol * tol) * bnorm2
    it = 0
    res2 = float(_dot(r, r)[0])
    while res2 > target and it < max_iter:
        for _ in range(min(check_every, max_iter - it)):
            Ap = apply(p)
            pAp = _eval_with_dot(Ap, p)
            alpha = dr.select(pAp > 0, rz / pAp, 0.0)
            r = dr.fma(-alpha, Ap, r)
            if precond is None:
                z = r
                rz_new = _eval_with_dot(r, r)
            else:
                dr.eval(r)
                z = precond(r)
                rz_new = _dot(r, z)
            beta = dr.select(rz > 0, rz_new / rz, 0.0)
            # x and p in one kernel (x takes the old p)
            x, p = dr.fma(alpha, p, x), dr.fma(beta, p, z)
            rz = rz_new
            dr.eval(x, p, rz)
            it += 1
        if target > 0.0 or it >= max_iter:
            res2 = float(_dot(r, r)[0])
    if remove_mean:
        x = x - dr.mean(x)
        dr.eval(x)
    return x, SolveStats(it, (max(res2, 0.0) / bnorm2) ** 0.5)


def jacobi_sweep(g: FluidGrid, x: Float, b: Float, lattice: int | None = None) -> Float:
    """One Jacobi sweep for ``neg_laplacian(x) = b`` on cell-centred fields (evaluated).

    ``x_new = (b + Σ_in-domain neighbours x_n) / (number of in-domain neighbours)``:
    a smoother (and the 12-byte-per-cell reference kernel of docs/validation.md);
    convergent but slow (O(n²) sweeps), so the projection uses :func:`cg`.
    """
    if lattice is not None:
        raise ValueError("jacobi_sweep: only cell-centred (pressure) fields are supported")
    acc = Float(b)
    diag = Float(0.0)
    for xn, inside in _neighbours(g, x, None):
        if inside is None:
            acc += xn
            diag += 1.0
        else:
            acc += dr.select(inside, xn, 0.0)
            diag += dr.select(inside, 1.0, 0.0)
    out = dr.select(diag > 0, acc / dr.maximum(diag, 1.0), x)
    dr.eval(out)
    return out
