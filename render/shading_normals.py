"""Shading normals of picture meshes: authored ones honoured, smooth ones made otherwise.

A Mitsuba mesh without vertex normals is shaded flat: a 32 × 16 UV sphere then
shows its facets, and the flames' light on it falls in facet-shaped blocks.

* **Authored normals** arrive as one normal per triangle corner (``(T, 3, 3)``,
  read from ``normals`` / ``primvars:normals`` in any interpolation, indexed or
  not, by :mod:`usdfire.stage.normals`). Corners of one vertex with the same
  normal share a picture vertex; different normals (a cube's faceVarying
  normals) split it, so hard edges stay hard.
* **No normals, no subdivision**: smooth vertex normals split at a crease angle
  (CREASE_ANGLE_DEG, 30°): the faces round a vertex fall into smoothing groups,
  joined across every edge whose two faces turn less than the crease angle, and
  each group gets the area-weighted mean normal of its faces, so a cube keeps
  its edges and a coarse sphere is round.
* **Subdivision surfaces**: the refined mesh's smooth vertex normals (no crease).

:func:`split_by_corner_normals` returns the picture vertices as indices into the
input vertices, so every per-vertex attribute follows by a gather.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

#: faces meeting at a smaller angle than this share a smooth normal, degrees
CREASE_ANGLE_DEG = 30.0


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-30)


def face_normals(P: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """(T, 3) area-weighted face normals (length = 2 × area)."""
    c = P[tris]
    return np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])


def smooth_vertex_normals(P: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """(V, 3) unit vertex normals: the area-weighted mean of the faces round each vertex."""
    fn = face_normals(np.asarray(P, dtype=np.float64), np.asarray(tris, dtype=np.int64))
    vn = np.zeros((len(P), 3))
    for k in range(3):
        np.add.at(vn, tris[:, k], fn)
    return _unit(vn)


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
        return smooth_vertex_normals(P, tris)[tris]
    # smoothing groups: the corners of one vertex are joined across every edge whose
    # two faces turn less than the crease angle; a group's normal is the area-weighted
    # sum of its faces' normals
    corner_v = tris.reshape(-1)
    corner_f = np.repeat(np.arange(T), 3)
    j = np.tile(np.arange(3), T)
    a_v = corner_v
    b_v = tris[corner_f, (j + 1) % 3]
    key = np.sort(np.stack([a_v, b_v], 1), axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    ks = key[order]
    same = np.all(ks[1:] == ks[:-1], axis=1)
    i0, i1 = order[:-1][same], order[1:][same]          # two half-edges of one edge
    f0, f1 = corner_f[i0], corner_f[i1]
    smooth = np.einsum("ij,ij->i", fu[f0], fu[f1]) >= np.cos(np.radians(crease_deg)) - 1e-9
    i0, i1, f0, f1 = i0[smooth], i1[smooth], f0[smooth], f1[smooth]
    # corner ids: 3 f + local index of the vertex in f
    def corner_of(f, v):
        k = np.argmax(tris[f] == v[:, None], axis=1)
        return 3 * f + k
    ea, eb = a_v[i0], b_v[i0]
    src = np.r_[corner_of(f0, ea), corner_of(f0, eb)]
    dst = np.r_[corner_of(f1, ea), corner_of(f1, eb)]
    g = sparse.coo_matrix((np.ones(src.size), (src, dst)), shape=(3 * T, 3 * T))
    _, comp = csgraph.connected_components(g, directed=False)
    gn = np.zeros((comp.max() + 1, 3))
    np.add.at(gn, comp, fn[corner_f])
    out = _unit(gn[comp])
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
