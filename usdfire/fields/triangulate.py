"""Polygon meshes to triangles: USD's ``faceVertexCounts`` / ``faceVertexIndices``
(any polygon sizes) fan-triangulated, keeping the input vertex order.

Used by the stage reader (fuel meshes), its validation pass and the renderer,
so all three see the same triangles.
"""
from __future__ import annotations

import numpy as np


def triangulate(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons: (F,) counts and flat indices -> (T, 3) vertex indices."""
    return triangulate_with_source(counts, indices)[0]


def triangulate_with_source(counts, indices) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`triangulate`, plus the source polygon of each triangle."""
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ntri = np.maximum(counts - 2, 0)
    poly = np.repeat(np.arange(len(counts)), ntri)
    # k-th triangle of a polygon: (v0, v_{k+1}, v_{k+2})
    k = np.arange(ntri.sum()) - np.repeat(np.cumsum(ntri) - ntri, ntri)
    s = starts[poly]
    tris = np.stack([indices[s], indices[s + k + 1], indices[s + k + 2]], axis=1)
    return tris, poly
