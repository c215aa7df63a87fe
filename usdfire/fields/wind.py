"""Wind basis fields V_i(x, t), the user wind V = Σ b_i V_i and the flame wind
(V plus buoyancy), shared by the front, flame and voxel solvers.

Arrays in, arrays out: ``x`` is (N, 3) world positions in stage units, the
result is (N, 3) velocities in stage units per second.

Every basis field below is a *shape* of unit scale (dimensionless, or unit
speed at a reference distance); :func:`evaluate_basis` multiplies it by the
spatial falloff and by b_i(t) (``fire:wind:speed`` converted to stage
units/s). Types:

* ``uniform``    constant unit direction;
* ``vortex``     Rankine vortex, right-handed about ``direction``;
* ``radial``     unit vectors away from the origin;
* ``turbulence`` curl of a random Fourier vector potential: divergence-free
  exactly, smooth (C^inf), travelling in time; RMS speed 1 (space average);
* ``field``      trilinear sample of a vec3 grid (stored in stage units/s,
  read scaled by metersPerUnit, so at ``speed = 1`` m/s the result is the
  grid's wind as stored), zero outside the grid.
"""
from __future__ import annotations

import numpy as np

from usdfire.model import WindBasis


def _falloff(basis: WindBasis, x: np.ndarray) -> np.ndarray:
    """Smooth spatial falloff (N,) in [0, 1]: 1 at the origin, 0 beyond ``radius``.

    ``radius == 0`` means unbounded (falloff 1 everywhere). The profile is
    (1 - (d/R)²)², C¹ at d = R.
    """
    if basis.radius <= 0.0:
        return np.ones(x.shape[0])
    d2 = np.sum((x - basis.origin) ** 2, axis=1) / basis.radius ** 2
    return np.clip(1.0 - d2, 0.0, 1.0) ** 2


def uniform(basis: WindBasis, x: np.ndarray, t: float) -> np.ndarray:
    """Constant unit direction."""
    return np.broadcast_to(basis.direction, x.shape).copy()


def vortex(basis: WindBasis, x: np.ndarray, t: float) -> np.ndarray:
    """Rotation about the axis through the origin, right-handed about ``direction``.

    Unit speed at distance ``radius`` (or 1 stage unit when unbounded), growing
    linearly inside that core and falling as 1/r outside it (a Rankine vortex).
    """
    axis = basis.direction
    rel = x - basis.origin
    radial = rel - np.outer(rel @ axis, axis)
    r = np.linalg.norm(radial, axis=1)
    core = basis.radius if basis.radius > 0 else 1.0
    tangent = np.cross(axis, radial)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(r < core, 1.0 / core, np.where(r > 0, core / np.maximum(r, 1e-30) ** 2, 0.0))
    return tangent * scale[:, None]


def radial(basis: WindBasis, x: np.ndarray, t: float) -> np.ndarray:
    """Unit vectors pointing away from the origin (0 at the origin)."""
    rel = x - basis.origin
    n = np.linalg.norm(rel, axis=1, keepdims=True)
    return np.divide(rel, n, out=np.zeros_like(rel), where=n > 0)


#: number of Fourier modes of the turbulence potential
TURBULENCE_MODES: int = 32
#: band of wave numbers, as multiples of 2π·frequency
TURBULENCE_BAND: tuple[float, float] = (0.7, 1.3)


def turbulence_modes(basis: WindBasis) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The seeded modes of the turbulence potential.

    The vector potential is ψ(x, t) = c Σ_m A_m sin(k_m·x − ω_m t + φ_m) and the
    wind is its curl, V = ∇×ψ = c Σ_m (k_m × A_m) cos(k_m·x − ω_m t + φ_m),
    which has zero divergence identically (∇·∇× = 0; here each term is
    ∝ k_m·(k_m × A_m) = 0). ``A_m`` ⊥ ``k_m`` with |A_m| = 1/|k_m|, so every
    term has unit amplitude and c = sqrt(2/M) gives a space-averaged RMS speed
    of 1.

    * |k_m| = 2π·``frequency``·U(0.7, 1.3) (1/stage unit), directions uniform
      on the sphere: features of size ~ 1/``frequency``.
    * ω_m = |k_m|·U_ref·U(0.5, 1) with U_ref = max |speed samples| (stage
      units/s): the pattern changes at the frequency times the speed (eddy
      turnover), with a constant rate so the field stays smooth in time when
      the speed is animated.
    * φ_m uniform in [0, 2π). Everything drawn from ``basis.seed``.

    Returns ``(k (M,3), e (M,3) = c·k×A, omega (M,), phase (M,))``.
    """
    rng = np.random.default_rng([int(basis.seed) & 0xFFFFFFFF, 0x7475726B])  # "turk"
    m = TURBULENCE_MODES
    kdir = rng.normal(size=(m, 3))
    kdir /= np.linalg.norm(kdir, axis=1, keepdims=True)
    kmag = 2.0 * np.pi * basis.frequency * rng.uniform(*TURBULENCE_BAND, size=m)
    # a unit vector perpendicular to k: project a random vector out of k
    a = rng.normal(size=(m, 3))
    a -= np.sum(a * kdir, axis=1, keepdims=True) * kdir
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    k = kdir * kmag[:, None]
    amp = a / kmag[:, None]                               # |A_m| = 1/|k_m|
    e = np.sqrt(2.0 / m) * np.cross(k, amp)               # unit-amplitude term, scaled
    u_ref = float(np.max(np.abs(basis.speed_values))) if basis.speed_values.size else 0.0
    omega = kmag * u_ref * rng.uniform(0.5, 1.0, size=m)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=m)
    return k, e, omega, phase


def turbulence(basis: WindBasis, x: np.ndarray, t: float) -> np.ndarray:
    """Curl noise: divergence-free, smooth, time-varying, RMS speed 1 (see
    :func:`turbulence_modes`), relative to the prim's origin."""
    k, e, omega, phase = turbulence_modes(basis)
    theta = (x - basis.origin) @ k.T - omega[None, :] * t + phase[None, :]   # (N, M)
    return np.cos(theta) @ e


def field(basis: WindBasis, x: np.ndarray, t: float) -> np.ndarray:
    """Trilinear sample of ``basis.grid`` (nx, ny, nz, 3).

    Voxel centres are at ``grid_index_to_world @ (i, j, k, 1)``. Inside the
    grid's box (index coordinates in [-0.5, n - 0.5] on every axis) the value
    is interpolated between voxel centres (clamped to the outermost centres
    in the last half voxel); outside the box the wind is zero.
    """
    if basis.grid is None or basis.grid_index_to_world is None:
        raise ValueError(f"{basis.path}: fire:wind:file = {basis.field_file!r}: type 'field' "
                         f"needs a vec3 grid, none was loaded")
    g = np.asarray(basis.grid)
    if g.ndim != 4 or g.shape[3] != 3:
        raise ValueError(f"{basis.path}: fire:wind:file = {basis.field_file!r}: grid shape "
                         f"{g.shape} is not (nx, ny, nz, 3)")
    inv = np.linalg.inv(np.asarray(basis.grid_index_to_world, dtype=np.float64))
    ijk = x @ inv[:3, :3].T + inv[:3, 3]
    n = np.array(g.shape[:3])
    inside = np.all((ijk >= -0.5) & (ijk <= n - 0.5), axis=1)
    c = np.clip(ijk, 0.0, n - 1)
    i0 = np.minimum(np.floor(c).astype(np.int64), np.maximum(n - 2, 0))
    f = c - i0
    i1 = np.minimum(i0 + 1, n - 1)
    out = np.zeros(x.shape, dtype=np.float64)
    for dx in (0, 1):
        ix = i1[:, 0] if dx else i0[:, 0]
        wx = f[:, 0] if dx else 1.0 - f[:, 0]
        for dy in (0, 1):
            iy = i1[:, 1] if dy else i0[:, 1]
            wy = f[:, 1] if dy else 1.0 - f[:, 1]
            for dz in (0, 1):
                iz = i1[:, 2] if dz else i0[:, 2]
                wz = f[:, 2] if dz else 1.0 - f[:, 2]
                out += (wx * wy * wz)[:, None] * g[ix, iy, iz]
    out[~inside] = 0.0
    return out


FIELD_TYPES = {"uniform": uniform, "vortex": vortex, "radial": radial,
               "turbulence": turbulence, "field": field}


def basis_function(basis: WindBasis, table: dict | None = None):
    """The function of ``basis.type`` in ``table`` (default :data:`FIELD_TYPES`; the
    Dr.Jit kernel passes its own); ValueError naming the prim and the type if absent."""
    table = FIELD_TYPES if table is None else table
    try:
        return table[basis.type]
    except KeyError:
        raise ValueError(f"{basis.path}: fire:wind:type = {basis.type!r} is not supported "
                         f"(supported: {', '.join(sorted(table))})") from None


def evaluate_basis(basis: WindBasis, x: np.ndarray, t: float) -> np.ndarray:
    """b_i(t) · falloff(x) · V_i(x, t) for one basis field."""
    v = basis_function(basis)(basis, x, t)
    return v * (float(basis.strength(t)) * _falloff(basis, x))[:, None]


def user_wind(winds, x: np.ndarray, t: float) -> np.ndarray:
    """The user wind V(x, t) = Σ b_i V_i(x, t) of ``winds`` (a sequence of
    :class:`WindBasis`), stage units/s, no buoyancy: (N, 3) in, (N, 3) out."""
    x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
    v = np.zeros_like(x)
    for w in winds:
        v += evaluate_basis(w, x, float(t))
    return v


def up_direction(gravity: np.ndarray) -> np.ndarray:
    """Unit vector against gravity (the direction flames rise in still air)."""
    g = np.asarray(gravity, dtype=np.float64)
    n = float(np.linalg.norm(g))
    if n == 0.0:
        raise ValueError(f"gravity = {g.tolist()} has zero length: flames have no up")
    return -g / n


def default_buoyancy(gravity: np.ndarray, peak_length: float) -> float:
    """Buoyant rise speed of a flame, stage units/s: the Froude scale sqrt(|g| L).

    Flame gas rises at a speed of the order of sqrt(g·L) for a flame of length
    L (e.g. 1.4 m/s for L = 0.2 m), so a 1 m/s cross wind leans a default flame
    by ~35° and a still-air flame stands straight up.
    """
    return float(np.sqrt(np.linalg.norm(gravity) * max(float(peak_length), 0.0)))


def flame_wind(inputs, x: np.ndarray, t: float, buoyancy: float) -> np.ndarray:
    """The wind that moves flames: V(x, t) = Σ b_i V_i(x, t) + buoyancy · up.

    ``inputs`` is a :class:`usdfire.model.SimInputs` (its ``winds`` and
    ``gravity``); ``x`` (N, 3) stage units; ``t`` seconds; ``buoyancy`` the
    rise speed in stage units/s along −gravity (see :func:`default_buoyancy`).
    Returns (N, 3) stage units/s.
    """
    v = user_wind(inputs.winds, x, t)
    if buoyancy:
        v += float(buoyancy) * up_direction(inputs.gravity)
    return v
