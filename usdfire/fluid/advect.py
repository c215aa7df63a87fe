"""Advection (Stam 1999, step 2): w2(x) = w1(p(x, -dt)) by the method of characteristics.

Schemes (``scheme``):

* ``"semi-lagrangian"``: trace every sample back along the velocity and
  interpolate trilinearly there. Unconditionally stable (the result is a
  convex combination of old values), first order; its numerical viscosity is
  of order U·h.
* ``"maccormack"``: Selle et al. 2008: forward trace φ̂ = A(φ, dt), backward
  trace φ̃ = A(φ̂, −dt), φ = φ̂ + (φ − φ̃)/2, clamped to the min/max of the 8
  values the forward trace interpolated — so it stays bounded (stable for any
  dt) and is second order where the field is smooth.

Traces (``trace``): ``"euler"`` (x − dt·u(x), the velocity at the sample from
the MAC averages) or ``"rk2"`` (midpoint: x − dt·u(x − dt/2·u(x))).

Velocity in stage units / s, dt in seconds (any dt >= 0). Each public
function evaluates its outputs (one kernel per field).
"""
from __future__ import annotations

from usdfire.backend import Array3f, Float, dr
from usdfire.fluid import stencil as st
from usdfire.fluid.grid import FluidGrid

SCHEMES = ("semi-lagrangian", "maccormack")
TRACES = ("euler", "rk2")

Vel = tuple[Float, Float, Float]


def _departure(g: FluidGrid, vel: Vel, lattice: int | None, dt: float, trace: str) -> Array3f:
    """Grid-unit points p(x, −dt) for every sample of a lattice (dt may be negative)."""
    X = st.lattice_positions(g, lattice)
    u = st.velocity_on_lattice(g, vel, lattice)
    s = dt / g.h
    if trace == "rk2":
        mid = X - (0.5 * s) * u
        u = st.velocity_at(g, vel, mid)
    return X - s * u


def _check(scheme: str, trace: str) -> None:
    if scheme not in SCHEMES:
        raise ValueError(f"fluid advection: scheme {scheme!r} not in {SCHEMES}")
    if trace not in TRACES:
        raise ValueError(f"fluid advection: trace {trace!r} not in {TRACES}")


def advect_field(g: FluidGrid, field: Float, lattice: int | None, vel: Vel, dt: float,
                 scheme: str = "semi-lagrangian", trace: str = "euler") -> Float:
    """Advect one lattice field (a scalar, or one velocity component) by ``vel`` over ``dt``."""
    _check(scheme, trace)
    if dt == 0.0:
        return Float(field)
    P = _departure(g, vel, lattice, dt, trace)
    if scheme == "semi-lagrangian":
        out = st.sample(g, field, lattice, P)
    else:
        fwd, lo, hi = st.sample(g, field, lattice, P, bounds=True)
        dr.eval(fwd, lo, hi)
        back = st.sample(g, fwd, lattice, _departure(g, vel, lattice, -dt, trace))
        out = dr.clip(fwd + 0.5 * (field - back), lo, hi)
    if lattice is not None:
        out = st.zero_walls(g, out, lattice)
    dr.eval(out)
    return out


def advect_scalar(g: FluidGrid, q: Float, vel: Vel, dt: float,
                  scheme: str = "semi-lagrangian", trace: str = "euler") -> Float:
    """Advect a cell-centred scalar (smoke density, temperature in K)."""
    return advect_field(g, q, None, vel, dt, scheme, trace)


def advect_velocity(g: FluidGrid, vel: Vel, dt: float,
                    scheme: str = "semi-lagrangian", trace: str = "euler") -> Vel:
    """Self-advection of the face velocities: every component traced in the same ``vel``."""
    _check(scheme, trace)
    if dt == 0.0:
        return tuple(Float(v) for v in vel)  # type: ignore[return-value]
    if scheme == "semi-lagrangian":
        if trace == "euler":
            # one fused kernel: the three lattices share their face-velocity fetches
            us = st.face_velocities(g, vel)
            ijk = [Float(x) for x in st.coords(g)]
            s = dt / g.h
            out = []
            for c in range(3):
                # lattice-local departure ijk - s u, the MAC-average weight folded into one fma
                S = Array3f(*(dr.fma(v, -s * w, ijk[a]) for a, (v, w) in enumerate(us(c, raw=True))))
                out.append(st.zero_walls(g, st.sample(g, vel[c], c, S, local=True), c))
        else:
            out = []
            for c in range(3):
                P = _departure(g, vel, c, dt, trace)
                out.append(st.zero_walls(g, st.sample(g, vel[c], c, P), c))
        dr.eval(*out)
        return tuple(out)  # type: ignore[return-value]
    return tuple(advect_field(g, vel[c], c, vel, dt, scheme, trace) for c in range(3))  # type: ignore[return-value]
