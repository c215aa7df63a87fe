"""Projection (Stam 1999, step 4): solve ∇²q = ∇·w, then u = w − ∇q.

On the MAC grid the discrete divergence of a cell is the net face flux,
``div = Σ_a (w_a[i+1] − w_a[i]) / h`` (1/s), the pressure-like ``q`` is
cell-centred and its gradient lives on the faces, so ``div(w − ∇q)`` is
exactly the residual of the Poisson solve: the result is divergence-free to
the stated solver tolerance (relative residual ``‖r‖/‖b‖ ≤ tol``, default
1e-5). Fixed walls: zero normal velocity and zero normal gradient of q;
periodic: everything wraps.
"""
from __future__ import annotations

from usdfire.backend import Float, dr
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.linsolve import SolveStats, cg, neg_laplacian

Vel = tuple[Float, Float, Float]


def divergence(g: FluidGrid, vel: Vel) -> Float:
    """Cell-centred ∇·u, 1/s (evaluated)."""
    i, j, k = st.coords(g)
    ijk = [i, j, k]
    acc = Float(0.0)
    for a in range(3):
        up = list(ijk)
        up[a] = ijk[a] + 1
        acc += st.fetch(g, vel[a], a, *up) - st.fetch(g, vel[a], a, *ijk)
    out = acc * (1.0 / g.h)
    dr.eval(out)
    return out


def subtract_gradient(g: FluidGrid, vel: Vel, q: Float) -> Vel:
    """``w − ∇q`` on the faces (q in stage units²/s; evaluated)."""
    i, j, k = st.coords(g)
    ijk = [i, j, k]
    out = []
    for c in range(3):
        dn = list(ijk)
        dn[c] = ijk[c] - 1
        grad = (st.fetch(g, q, None, *ijk) - st.fetch(g, q, None, *dn)) * (1.0 / g.h)
        out.append(st.zero_walls(g, vel[c] - grad, c))
    dr.eval(*out)
    return tuple(out)  # type: ignore[return-value]


def solve_pressure(g: FluidGrid, div: Float, q0: Float | None = None, *, tol: float = 1e-5,
                   max_iter: int | None = None, multigrid: bool = True) -> tuple[Float, SolveStats]:
    """q with ∇²q = div (Neumann or periodic; q has zero mean), warm-started from ``q0``.

    CG preconditioned by a multigrid V-cycle (:mod:`usdfire.fluid.multigrid`) when
    the grid coarsens (even sizes >= 8) and ``multigrid``; plain CG otherwise.
    ``max_iter`` None: 100 preconditioned / 2000 plain iterations (MG-PCG needs
    ~7–25 to 1e-5; hitting the cap shows in the returned residual).
    """
    from usdfire.fluid.multigrid import preconditioner
    b = -(g.h * g.h) * div          # h²(−∇²) q = −h² div
    pc = preconditioner(g) if multigrid else None
    if max_iter is None:
        max_iter = 100 if pc is not None else 2000
    return cg(lambda x: neg_laplacian(g, x, None), b, q0, tol=tol, max_iter=max_iter,
              remove_mean=True, precond=pc)


def project(g: FluidGrid, vel: Vel, q0: Float | None = None, *, tol: float = 1e-5,
            max_iter: int | None = None, multigrid: bool = True) -> tuple[Vel, Float, SolveStats]:
    """The divergence-free part of ``vel``; also returns q (to warm-start the next solve)."""
    div = divergence(g, vel)
    q, stats = solve_pressure(g, div, q0, tol=tol, max_iter=max_iter, multigrid=multigrid)
    return subtract_gradient(g, vel, q), q, stats
