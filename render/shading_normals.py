"""Shading normals of picture meshes: authored ones honoured, smooth ones made otherwise.

A Mitsuba mesh without vertex normals is shaded flat: a 32 × 16 UV sphere then
shows its facets, and the flames' light on it falls in facet-shaped blocks.

* **Authored normals** arrive as one normal per triangle corner (``(T, 3, 3)``,
  read from ``normals`` / ``primvars:normals`` in any interpolation, indexed or
  not, by :mod:`usdfire.stage.normals`). Corners of one vertex with the same
  normal share a picture vertex; different normals (a cube's faceVarying
  normals) split it, so hard edges stay hard.
* **No normals, no subdivision**: smooth vertex normals split at a crease angle
  (CREASE_ANGLE_DEG, 30°): each corner averages the area-weighted normals of
  the faces round its vertex that turn less than the crease angle from its own
  face, so a cube keeps its edges and a sphere is round.
* **Subdivision surfaces**: the refined mesh's smooth vertex normals (no crease).

:func:`split_by_corner_normals` returns the picture vertices as indices into the
input vertices, so every per-vertex attribute follows by a gather.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

#: faces meeting at a smaller angle than this share a smooth normal, degrees
CREASE_ANGLE_DEG = 30.0


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-30)


def face_normals(P: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """(T, 3) area-weighted face normals (length = 2 × area)."""
    c = P[tris]
    return np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])


def smooth_corner_normals(P: np.ndarray, tris: np.ndarray,
                          crease_deg: float = CREASE_ANGLE_DEG) -> np.ndarray:
    """(T, 3, 3) unit normal per triangle corner: the area-weighted mean of the faces
    round the corner's vertex within ``crease_deg`` of the corner's own face
    (≥ 180: plain smooth vertex normals)."""
    P = np.asarray(P, dtype=np.float64)
    tris = np.asarray(tris, dtype=np.int64)
    fn = face_normals(P, tris)
    fu = _unit(fn)
    T = len(tris)
    if crease_deg >= 180.0:
        vn = np.zeros_like(P)
        for k in range(3):
            np.add.at(vn, tris[:, k], fn)
        return _unit(vn)[tris]
    # vertex -> incident faces (CSR), then every (corner, incident face) pair
    V = len(P)
    inc = sparse.csr_matrix((np.ones(3 * T), (tris.reshape(-1), np.repeat(np.arange(T), 3))),
                            shape=(V, T))
    corner_v = tris.reshape(-1)
    corner_f = np.repeat(np.arange(T), 3)
    deg = np.diff(inc.indptr)
    cnt = deg[corner_v]
    pair_c = np.repeat(np.arange(3 * T), cnt)
    start = inc.indptr[corner_v]
    off = np.arange(pair_c.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    pair_g = inc.indices[np.repeat(start, cnt) + off]
    cosang = np.einsum("ij,ij->i", fu[corner_f[pair_c]], fu[pair_g])
    ok = cosang >= np.cos(np.radians(crease_deg)) - 1e-9
    out = np.zeros((3 * T, 3))
    np.add.at(out, pair_c[ok], fn[pair_g[ok]])
    out = _unit(out)
    bad = np.linalg.norm(out, axis=1) < 0.5
    out[bad] = fu[corner_f[bad]]
    return out.reshape(T, 3, 3)


def split_by_corner_normals(tris: np.ndarray, corner_normals: np.ndarray, decimals: int = 5):
    """(source vertex (N,), tris (T, 3) into the new vertices, normals (N, 3)): one
    picture vertex per distinct (vertex, normal) pair."""
    tris = np.asarray(tris, dtype=np.int64)
    n = _unit(np.asarray(corner_normals, dtype=np.float64).reshape(-1, 3))
    key = np.column_stack([tris.reshape(-1).astype(np.float64), np.round(n, decimals)])
    uniq, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    src = tris.reshape(-1)[first]
    normals = np.zeros((len(uniq), 3))
    np.add.at(normals, inv, n)
    return src, inv.reshape(-1, 3), _unit(normals)


def transform_normals(N: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Normals (…, 3) through the 4×4 local → world matrix M (inverse transpose), unit."""
    A = np.linalg.inv(np.asarray(M, dtype=np.float64)[:3, :3]).T
    return _unit(np.asarray(N, dtype=np.float64) @ A.T)
