"""Flame skeletons: chains of n + 1 particles that follow the wind.

Beaudoin et al. 2001: s_0 is the root and s_i = s_{i−1} + (l(t)/n)·V(s_{i−1}).
Here V is **normalised** (V̂ = V/|V|), so every segment is exactly l/n long and
the skeleton's arc length is exactly l(t) whatever the wind speed; the wind
sets the flame's *shape*, the lifetime curve sets its *length*. Where |V| = 0
the segment points along ``fallback`` (the up direction).

Everything is vectorised over all flames: one wind evaluation of N points per
segment, n evaluations in all.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from usdfire.render_model import WIDTH_RATIO   # the written widths' taper, shared with the renderer

WindFn = Callable[[np.ndarray, float], np.ndarray]


def build_skeletons(roots: np.ndarray, lengths: np.ndarray, segments: int, wind: WindFn,
                    t: float, fallback: np.ndarray, collider=None) -> np.ndarray:
    """(N, n+1, 3) skeleton particles, root first, stage units.

    ``roots`` (N, 3) stage units; ``lengths`` (N,) ≥ 0 stage units; ``segments``
    n ≥ 1; ``wind(x (M,3), t) -> (M,3)`` stage units/s; ``t`` seconds;
    ``fallback`` (3,) unit direction used where the wind vanishes;
    ``collider`` (:class:`usdfire.flames.collide.Collider` or None): a segment
    that enters the fuel is turned out of it at its length
    (:meth:`~usdfire.flames.collide.Collider.slide`).
    """
    roots = np.asarray(roots, dtype=np.float64).reshape(-1, 3)
    step = np.asarray(lengths, dtype=np.float64).reshape(-1, 1) / segments
    out = np.empty((roots.shape[0], segments + 1, 3))
    out[:, 0] = roots
    if roots.shape[0] == 0:
        return out
    fallback = np.asarray(fallback, dtype=np.float64)
    for i in range(1, segments + 1):          # n wind evaluations, each over all flames
        s = out[:, i - 1]
        v = wind(s, t)
        speed = np.linalg.norm(v, axis=1, keepdims=True)
        vhat = np.where(speed > 1e-12, v / np.where(speed > 1e-12, speed, 1.0), fallback)
        out[:, i] = s + step * vhat
        if collider is not None:
            out[:, i] = collider.slide(s, out[:, i], step)
    return out


def taper_widths(lengths: np.ndarray, segments: int, ratio: float = WIDTH_RATIO) -> np.ndarray:
    """(N·(n+1),) per-vertex curve widths: ``ratio·l`` at the root, linear to 0 at the tip."""
    frac = 1.0 - np.arange(segments + 1) / segments
    return (ratio * np.asarray(lengths, dtype=np.float64)[:, None] * frac[None, :]).reshape(-1)


def drift(base: np.ndarray, wind: WindFn, t: float, dt: np.ndarray | float) -> np.ndarray:
    """Detached base update s_0(t + Δt) = s_0(t) + Δt·V(s_0(t), t) (forward Euler).

    ``dt`` scalar or (N,) seconds (a flame that detached inside the step drifts
    only for the rest of it).
    """
    base = np.asarray(base, dtype=np.float64).reshape(-1, 3)
    if base.shape[0] == 0:
        return base.copy()
    return base + np.asarray(dt, dtype=np.float64).reshape(-1, 1) * wind(base, t)
