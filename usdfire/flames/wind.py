"""Wind basis fields V_i(x, t) and the flame wind V = Σ b_i V_i.

Arrays in, arrays out: ``x`` is (N, 3) world positions in stage units, the
result is (N, 3) velocities in stage units per second.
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


FIELD_TYPES = {"uniform": uniform, "vortex": vortex, "radial": radial}


def evaluate_basis(basis: WindBasis, x: np.ndarray, t: float) -> np.ndarray:
    """b_i(t) · falloff(x) · V_i(x, t) for one basis field."""
    try:
        fn = FIELD_TYPES[basis.type]
    except KeyError:
        raise ValueError(f"{basis.path}: fire:wind:type = {basis.type!r} is not supported "
                         f"(supported: {', '.join(sorted(FIELD_TYPES))})") from None
    v = fn(basis, x, t)
    return v * (float(basis.strength(t)) * _falloff(basis, x))[:, None]
