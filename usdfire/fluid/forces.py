"""Body forces and source terms (Stam 1999, step 1: w1 = w0 + dt f), each stable for any dt.

* Buoyancy (Fedkiw, Stam & Jensen 2001): ``f = (β (T − T_amb) − α ρ) · up``
  with β = ``fire:fluid:buoyancy`` (stage units / s² per K), α the smoke
  weight (stage units / s² per unit density), ``up = −gravity / |gravity|``.
  Evaluated on the faces from the mean of the two adjacent cells.
* Cooling: ``dT/dt = −c (T − T_amb)`` integrated exactly,
  ``T ← T_amb + (T − T_amb) e^{−c dt}`` (c = ``fire:fluid:cooling``, 1/s).
* Source relaxation: velocity pulled toward an emitter velocity with the exact
  solution of ``du/dt = −(u − V)/τ``, weighted by the emitter coverage in [0, 1].
"""
from __future__ import annotations

import numpy as np

from usdfire.backend import Float, dr
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid
from usdfire.model import AMBIENT_K

Vel = tuple[Float, Float, Float]


def add_force(g: FluidGrid, vel: Vel, force: Vel, dt: float) -> Vel:
    """``w + dt f`` for a face-sampled force field (stage units / s²; evaluated)."""
    out = tuple(st.zero_walls(g, dr.fma(dt, force[c], vel[c]), c) for c in range(3))
    dr.eval(*out)
    return out  # type: ignore[return-value]


def buoyancy_force(g: FluidGrid, temperature: Float, density: Float, up: np.ndarray,
                   beta: float, alpha: float = 0.0, ambient: float = AMBIENT_K) -> Vel:
    """Face-sampled buoyancy (expressions; components with up[c] = 0 are 0)."""
    i, j, k = st.coords(g)
    ijk = [i, j, k]
    out = []
    for c in range(3):
        if up[c] == 0.0:
            out.append(Float(0.0))
            continue
        dn = list(ijk)
        dn[c] = ijk[c] - 1
        t_face = 0.5 * (st.fetch(g, temperature, None, *ijk) + st.fetch(g, temperature, None, *dn))
        f = beta * (t_face - ambient)
        if alpha != 0.0:
            r_face = 0.5 * (st.fetch(g, density, None, *ijk) + st.fetch(g, density, None, *dn))
            f = f - alpha * r_face
        out.append(float(up[c]) * f)
    return tuple(out)  # type: ignore[return-value]


def cool(temperature: Float, rate: float, dt: float, ambient: float = AMBIENT_K) -> Float:
    """Exact exponential relaxation toward ``ambient`` (rate in 1/s, >= 0; evaluated)."""
    if rate < 0:
        raise ValueError(f"fluid cooling rate {rate} must be >= 0")
    out = ambient + (temperature - ambient) * float(np.exp(-rate * dt))
    dr.eval(out)
    return out


def decay(field: Float, rate: float, dt: float) -> Float:
    """``field · e^{−rate dt}`` (smoke dissipation, rate in 1/s; evaluated)."""
    out = field * float(np.exp(-rate * dt)) if rate > 0 else Float(field)
    dr.eval(out)
    return out


def relax_velocity(g: FluidGrid, vel: Vel, target: Vel, coverage: Vel, tau: float, dt: float) -> Vel:
    """``u + min(cov, 1)(1 − e^{−dt/τ})(V − u)`` per face (τ in s, > 0; evaluated)."""
    a = float(1.0 - np.exp(-dt / tau)) if tau > 0 else 1.0
    out = tuple(st.zero_walls(g, vel[c] + (a * dr.minimum(coverage[c], 1.0)) * (target[c] - vel[c]), c)
                for c in range(3))
    dr.eval(*out)
    return out  # type: ignore[return-value]
