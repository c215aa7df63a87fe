"""Char and embers drawn from the arrival time inside every face, so the char line is the front.

Colouring mesh vertices by their own arrival time draws the char line along
mesh edges (a sawtooth on fine meshes, nothing at all on a floor of two
triangles). Here the picture mesh is refined where the front is:

1. on a mesh with an arrival lattice (``primvars:fire:ignitionTimeLattice``,
   :mod:`usdfire.fields.arrival`) every face the front crosses at the frame's
   time is split into its L² lattice sub-triangles, whose corners carry the
   lattice's arrival times (welded along shared edges);
2. every triangle that the front at the frame's time crosses (arrival below
   and above ``time`` at its corners) is split 1 → 4 at its edge midpoints,
   repeatedly, until its longest edge is at most ``detail`` (stage units,
   chosen by the caller from the mesh's size on screen, about a pixel). The
   arrival at a midpoint is the mean of its edge's ends: exact, as arrival is
   linear inside a sub-triangle.

Every vertex of the result is a fixed linear combination of the input
vertices (a sparse matrix), so colours, ``st`` and normals follow.

The look of a point with age a = (time − arrival) / fps seconds (burn window
W = ``fire:fuel:burnDuration``):

* a < 0: the base colour;
* a ≥ 0: the char colour at once (the char edge IS the front), and
* an ember band: blackbody emission whose temperature falls linearly from
  EMBER_TEMPERATURE at the front to EMBER_COLD at the end of the window,
  scaled like the smoke (Y = 2^exposure at 1500 K, :mod:`render.smoke`) times
  EMBER_EMISSIVITY; Planck's law makes it a bright band just behind the front.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

from usdfire.fields.arrival import ArrivalLattice, lattice_bary, node_index

#: glowing char at the front, K
EMBER_TEMPERATURE = 1250.0
#: the temperature at the end of the burn window (no visible glow), K
EMBER_COLD = 700.0
#: emissivity of the ember layer (relative to an optically thick 1500 K flame at exposure 0)
EMBER_EMISSIVITY = 0.6
#: at most this many picture triangles are added per mesh by the front refinement
MAX_REFINED_TRIANGLES = 400_000
#: arrival used in place of +inf (never) while interpolating, time codes
NEVER = 1e30


def _sub_triangles(level: int) -> np.ndarray:
    """(L², 3) node indices of the sub-triangles of one level-L face (same winding)."""
    L = int(level)
    out = []
    for i in range(L):
        for j in range(L - i):
            out.append((node_index(L, i, j), node_index(L, i + 1, j), node_index(L, i, j + 1)))
            if i + j < L - 1:
                out.append((node_index(L, i + 1, j + 1), node_index(L, i, j + 1),
                            node_index(L, i + 1, j)))
    return np.array(out, dtype=np.int64)


def expand_lattice(n_vertices: int, tris: np.ndarray, lattice: ArrivalLattice,
                   expand: np.ndarray | None = None):
    """(W (N, V) sparse weights of the new vertices over the input ones, tris (T', 3),
    arrival (N,)) where every face with ``expand`` (default: all) is replaced by its
    L² lattice sub-triangles and the others keep their corners; nodes on shared
    edges and corners are welded (same weights → one vertex)."""
    tris = np.asarray(tris, dtype=np.int64)
    L = lattice.level
    B = lattice_bary(L)                                          # (K, 3)
    K = len(B)
    F = len(tris)
    expand = np.ones(F, dtype=bool) if expand is None else np.asarray(expand, dtype=bool)
    ex, keep = np.flatnonzero(expand), np.flatnonzero(~expand)
    corner_nodes = np.array([0, K - 1, L])                       # corners 0, 1, 2
    f = np.r_[np.repeat(ex, K), np.repeat(keep, 3)]
    k = np.r_[np.tile(np.arange(K), ex.size), np.tile(corner_nodes, keep.size)]
    # key of a node: its integer weights (i/L) on the sorted global vertex ids
    w = np.rint(B[k] * L).astype(np.int64)                      # (n, 3)
    vid = np.where(w == 0, -1, tris[f])
    order = np.argsort(vid, axis=1, kind="stable")
    key = np.concatenate([np.take_along_axis(vid, order, axis=1),
                          np.take_along_axis(w, order, axis=1)], axis=1)
    uniq, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    T = np.full(len(uniq), NEVER)
    vals = lattice.values[f, k]
    np.minimum.at(T, inv, np.where(np.isfinite(vals), vals, NEVER))
    rows = np.repeat(np.arange(len(uniq)), 3)
    cols = tris[f[first]].reshape(-1)
    W = sparse.csr_matrix((B[k[first]].reshape(-1), (rows, cols)), shape=(len(uniq), n_vertices))
    sub = _sub_triangles(L)                                       # (L², 3)
    n_ex = ex.size * K
    new_tris = np.concatenate([inv[:n_ex].reshape(ex.size, K)[:, sub].reshape(-1, 3),
                               inv[n_ex:].reshape(keep.size, 3)])
    return W, new_tris, T


def refine_front(W, tris: np.ndarray, T: np.ndarray, P: np.ndarray, time: float, detail: float,
                 cage=None, band=None):
    """Split the triangles the front at ``time`` crosses until their edges are ≤ ``detail``.

    W (N, V) weights of the vertices, P (N, 3) their positions, T (N,) their arrival
    (time codes, NEVER = never). ``cage`` (a :class:`render.cage_arrival.CageArrival`
    of the subdivision surface ``P``, ``tris``): a midpoint takes the arrival at its
    closest cage point instead of its edge's mean. ``band`` (T,): triangles longer than
    it are split whatever their corners say (the front may cross between them).
    Returns (W, tris, T, P) of the refined mesh."""
    tris = np.asarray(tris, dtype=np.int64)
    band = np.full(len(tris), np.inf) if band is None else np.asarray(band, dtype=np.float64)
    fine = float(detail) if detail > 0 else np.inf
    added = 0
    for _ in range(24):
        t3 = T[tris]
        cross = (t3.min(axis=1) <= time) & (t3.max(axis=1) > time) & (t3.max(axis=1) < NEVER)
        c = P[tris]
        edge = np.linalg.norm(c - np.roll(c, 1, axis=1), axis=2).max(axis=1)
        split = np.flatnonzero((cross & (edge > fine)) | (edge > band))
        if split.size == 0 or added + 3 * split.size > MAX_REFINED_TRIANGLES:
            break
        added += 3 * split.size
        s = tris[split]
        e = np.concatenate([s[:, [0, 1]], s[:, [1, 2]], s[:, [2, 0]]])   # (3S, 2)
        e = np.sort(e, axis=1)
        ue, inv = np.unique(e, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        n0 = W.shape[0]
        mid = n0 + np.arange(len(ue))
        half = sparse.csr_matrix((np.full(2 * len(ue), 0.5),
                                  (np.repeat(np.arange(len(ue)), 2), ue.reshape(-1))),
                                 shape=(len(ue), n0))
        W = sparse.vstack([W, half @ W]).tocsr()
        pm = 0.5 * (P[ue[:, 0]] + P[ue[:, 1]])
        P = np.vstack([P, pm])
        T = np.r_[T, 0.5 * (T[ue[:, 0]] + T[ue[:, 1]]) if cage is None else cage.at(pm)]
        S = len(split)
        m01, m12, m20 = mid[inv[:S]], mid[inv[S:2 * S]], mid[inv[2 * S:]]
        a, b, cc = s[:, 0], s[:, 1], s[:, 2]
        new = np.concatenate([np.stack([a, m01, m20], 1), np.stack([m01, b, m12], 1),
                              np.stack([m20, m12, cc], 1), np.stack([m01, m12, m20], 1)])
        keep = np.ones(len(tris), dtype=bool)
        keep[split] = False
        tris = np.concatenate([tris[keep], new])
        band = np.r_[band[keep], np.tile(band[split], 4)]
    return W, tris, T, P


def burn_look(T: np.ndarray, time: float, fps: float, burn_duration: float, exposure: float = 0.0):
    """(char weight (N,) in {0, 1}, ember radiance (N, 3)) at arrival times T (time codes)."""
    from usdfire.render.smoke import blackbody_rgb, blackbody_xyz

    age = (float(time) - np.asarray(T, dtype=np.float64)) / max(float(fps), 1e-9)
    burnt = age >= 0.0
    char = burnt.astype(np.float64)
    u = np.clip(age / max(float(burn_duration), 1e-9), 0.0, 1.0)
    temp = EMBER_TEMPERATURE + (EMBER_COLD - EMBER_TEMPERATURE) * u
    scale = EMBER_EMISSIVITY * 2.0 ** float(exposure) / float(blackbody_xyz(1500.0)[1])
    glow = blackbody_rgb(temp) * scale
    glow[~burnt | (u >= 1.0)] = 0.0
    return char, glow


def burn_mesh(P: np.ndarray, tris: np.ndarray, arrival: np.ndarray | None,
              lattice: ArrivalLattice | None, time: float, detail: float, cage=None):
    """(W, tris, T, P) of the picture mesh of one fuel: lattice sub-triangles (if any),
    refined along the front at ``time``. ``arrival`` (V,) per-vertex time codes
    (inf = never) or None; ``lattice`` in time codes or None; ``cage`` the
    :class:`render.cage_arrival.CageArrival` of a refined subdivision surface
    (``P``, ``tris`` its refined mesh): the arrival is read on the cage at every
    vertex, and triangles over cage faces the front crosses are split down to the
    lattice spacing (``arrival`` is then unused)."""
    P = np.asarray(P, dtype=np.float64)
    V = len(P)
    band = None
    if lattice is not None and lattice.level > 1 and lattice.n_faces == len(tris):
        # only the faces the front crosses at ``time`` need the lattice's detail
        lo, hi = lattice.face_range()
        W, tris2, T = expand_lattice(V, tris, lattice, (lo <= time) & (hi > time))
    elif cage is not None:
        W = sparse.identity(V, format="csr")
        tris2 = np.asarray(tris, dtype=np.int64)
        T, vface = cage.at(P, with_face=True, cached=True)
        band = cage.band(float(time), vface, tris2)
    elif arrival is not None:
        W = sparse.identity(V, format="csr")
        tris2 = np.asarray(tris, dtype=np.int64)
        T = np.where(np.isfinite(arrival), arrival, NEVER).astype(np.float64)
    else:
        return sparse.identity(V, format="csr"), np.asarray(tris), None, P
    P2 = W @ P
    if detail > 0 or cage is not None:
        W, tris2, T, P2 = refine_front(W, tris2, T, P2, float(time), float(detail), cage, band)
    return W, tris2, T, P2
