"""Flame lifetimes: the clamped-quadratic length, per-flame variation, detachment.

Beaudoin et al. 2001 give each flame a life duration T and a length that is a
clamped quadratic of its age a (seconds), zero at birth and at death and
``peak`` at mid-life::

    l(a) = peak · max(0, 1 − (2a/T − 1)²),        0 ≤ a ≤ T.

Generalised here with a *plateau* P ≥ 0 (seconds) held at the peak between
the rising and the falling half, so that a candle flame grows over T/2, burns
steadily for P and dies over T/2 (P = 0 is the paper's curve). A flame's
total life is T + P.

Detached flames (rate ``detachRate`` per second, a Poisson process while the
flame lives) leave their root at age a_d and then shrink linearly from
l(a_d) to 0 at the end of their life:
``l_det(a) = l(a_d) · (T + P − a) / (T + P − a_d)``.

Per-flame variation: lifetime and peak are each multiplied by an independent
U(1 − 0.2, 1 + 0.2) factor (``VARIATION`` = 0.2).
"""
from __future__ import annotations

import numpy as np

#: relative ± spread of lifetime and peak length between flames
VARIATION: float = 0.2


def attached_length(age: np.ndarray, life: np.ndarray, peak: np.ndarray,
                    plateau: np.ndarray | float = 0.0) -> np.ndarray:
    """l(a) of the clamped quadratic with an optional plateau (stage units).

    ``age``, ``life`` (T > 0), ``peak`` (≥ 0), ``plateau`` (P ≥ 0) broadcast;
    0 for a < 0 or a > T + P.
    """
    age = np.asarray(age, dtype=np.float64)
    life = np.asarray(life, dtype=np.float64)
    plateau = np.asarray(plateau, dtype=np.float64)
    half = 0.5 * life
    # fold the plateau out: ages past T/2 + P map back to the falling half
    a = np.where(age <= half, age, np.where(age <= half + plateau, half, age - plateau))
    u = 2.0 * a / life - 1.0
    return np.asarray(peak, dtype=np.float64) * np.clip(1.0 - u * u, 0.0, 1.0) \
        * ((age >= 0.0) & (age <= life + plateau))


def flame_length(age: np.ndarray, life: np.ndarray, peak: np.ndarray, plateau: np.ndarray,
                 detach_age: np.ndarray) -> np.ndarray:
    """Length of each flame at ``age`` (stage units), attached or detached.

    ``detach_age`` is the age at which the flame detaches (``inf`` = never).
    Before it the attached curve applies; after it the flame shrinks linearly
    to 0 at its end of life T + P.
    """
    age = np.asarray(age, dtype=np.float64)
    total = life + plateau
    l_att = attached_length(age, life, peak, plateau)
    det = age > detach_age
    if not np.any(det):
        return l_att
    ad = np.where(det, detach_age, 0.0)
    l_d = attached_length(ad, life, peak, plateau)
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.clip((total - age) / (total - ad), 0.0, 1.0)
    frac = np.where(np.isfinite(frac), frac, 0.0)
    return np.where(det, l_d * frac, l_att)


def vary(rng: np.random.Generator, n: int, lifetime: float, peak: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-flame lifetime T (s) and peak length (stage units), each ×U(0.8, 1.2)."""
    f = rng.uniform(1.0 - VARIATION, 1.0 + VARIATION, size=(2, n))
    return lifetime * f[0], peak * f[1]


def detach_ages(rng: np.random.Generator, n: int, rate: float) -> np.ndarray:
    """Age (s) at which each flame would detach: Exponential(rate), inf if rate is 0.

    Drawing the whole waiting time at birth makes the detachment a Poisson
    process of ``rate`` per second that does not depend on the sub-step size.
    """
    if rate <= 0.0:
        return np.full(n, np.inf)
    return rng.exponential(1.0 / rate, size=n)
