"""Diffusion (Stam 1999, step 3): the implicit step (I − ν dt ∇²) w3 = w2.

Backward Euler, so stable for any ν·dt ≥ 0. Solved by conjugate gradients
(the matrix is SPD: I plus a positive semi-definite Laplacian) to a relative
residual ``‖r‖/‖b‖ ≤ tol`` (default 1e-6). A constant field is an exact
solution wherever the boundary rule is zero-gradient or periodic, so it is
left unchanged. Velocity components keep their wall faces at 0 (identity rows).

ν in stage units² / s (kinematic viscosity or a scalar's diffusivity), dt in s.
"""
from __future__ import annotations

from usdfire.backend import Float, dr
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid
from usdfire.fluid.linsolve import SolveStats, cg, neg_laplacian

Vel = tuple[Float, Float, Float]


def diffuse_field(g: FluidGrid, w: Float, lattice: int | None, nu: float, dt: float, *,
                  tol: float = 1e-6, max_iter: int = 500) -> tuple[Float, SolveStats]:
    """Solve (I + a·A) w3 = w2 with a = ν dt / h² and A = h²(−∇²) on one lattice."""
    if nu < 0 or dt < 0:
        raise ValueError(f"fluid diffusion: viscosity {nu} and dt {dt} must be >= 0")
    if nu == 0.0 or dt == 0.0:
        return Float(w), SolveStats(0, 0.0)
    a = nu * dt / (g.h * g.h)
    wall = st.wall_mask(g, lattice) if lattice is not None else None

    def apply(x: Float) -> Float:
        y = x + a * neg_laplacian(g, x, lattice)
        return y if wall is None else dr.select(wall, x, y)

    b = w if wall is None else dr.select(wall, 0.0, w)
    return cg(apply, b, Float(w), tol=tol, max_iter=max_iter)


def diffuse_velocity(g: FluidGrid, vel: Vel, nu: float, dt: float, *, tol: float = 1e-6,
                     max_iter: int = 500) -> Vel:
    """Implicit viscosity on all three face components."""
    return tuple(diffuse_field(g, vel[c], c, nu, dt, tol=tol, max_iter=max_iter)[0]
                 for c in range(3))  # type: ignore[return-value]
