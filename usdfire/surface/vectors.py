"""Row-wise vector helpers of the front solver: (N, 3) arrays in, arrays out.

``np.cross`` and ``np.linalg.norm`` carry a large fixed cost per call; the
front step calls these on every front vertex several times per sub-step.
"""
from __future__ import annotations

import numpy as np


def unit_rows(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v / |v|, |v|) row-wise; rows shorter than 1e-300 give the zero vector."""
    if v.ndim == 2:
        n = np.sqrt(np.einsum("ij,ij->i", v, v))[:, None]
    else:
        n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-300), n[..., 0]


def unit(v: np.ndarray) -> np.ndarray:
    """v / |v| row-wise (zero rows stay zero)."""
    return unit_rows(v)[0]


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (broadcasting one row against many)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def segment_lengths(pos: np.ndarray, other: np.ndarray) -> np.ndarray:
    """|pos[other[i]] - pos[i]| for every row i (stage units)."""
    seg = np.take(pos, other, axis=0)
    seg -= pos
    return np.sqrt(np.einsum("ij,ij->i", seg, seg))
