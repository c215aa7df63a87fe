"""Arrival time of a fire front at any point of a triangle mesh (seconds or time codes).

A front moving over a mesh reaches every surface point p at a time T(p). The
per-vertex record of T (``primvars:fire:ignitionTime``) only knows T at the
mesh vertices, which is useless on coarse meshes: on a floor of two triangles
ignited at its centre no vertex is reached for seconds while the burnt disc
grows. :class:`ArrivalLattice` stores T on a regular barycentric lattice of
level L inside every triangle (nodes ``(i, j)``, ``i + j <= L``, at barycentric
``(1 - (i + j)/L, i/L, j/L)``; L = 1 is the per-corner record) and interpolates
it linearly on the L² sub-triangles, so the region ``T <= t`` has the shape of
the front inside each face to within the lattice spacing. The sub-triangle
interpolation of a cone T = t0 + |p - c|/s (a circular front) puts its isolines
within h_L²/(8 r) of the circle of radius r (h_L = edge / L), which is what
makes the burnt disc on a coarse quad round.

Node order inside a face: row ``i`` = 0..L, then ``j`` = 0..L-i, i.e. node
``(i, j)`` has index ``i (L + 1) - i (i - 1)/2 + j``; ``(0, 0)`` is corner 0,
``(L, 0)`` corner 1, ``(0, L)`` corner 2. ``inf`` = never reached; a
sub-triangle with an ``inf`` node is ``inf`` inside (conservative: nothing
burns where the front may not have been).

Used by the surface solver (which fills it), flame planting (the burning test)
and the renderer (char and embers); arrays in, arrays out.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

#: the finest lattice level (nodes per face (L+1)(L+2)/2 = 153 at 16)
MAX_LEVEL = 16
#: the lattice spacing aimed at, as a fraction of the mesh's bounding-box diagonal
DETAIL_OF_DIAGONAL = 1.0 / 64.0
#: at most this many lattice nodes per mesh (the level drops to keep under it)
MAX_NODES = 2_000_000


def node_count(level: int) -> int:
    """Nodes per face of a level-``level`` lattice, (L + 1)(L + 2)/2."""
    return (level + 1) * (level + 2) // 2


@lru_cache(maxsize=32)
def lattice_bary(level: int) -> np.ndarray:
    """(K, 3) barycentric coordinates of the nodes of one face, in node order."""
    L = int(level)
    ij = [(i, j) for i in range(L + 1) for j in range(L + 1 - i)]
    a = np.array(ij, dtype=np.float64) / L
    b = np.column_stack([1.0 - a.sum(axis=1), a[:, 0], a[:, 1]])
    b.setflags(write=False)
    return b


def node_index(level: int, i, j):
    """Index of lattice node ``(i, j)`` (arrays welcome)."""
    L = int(level)
    i = np.asarray(i)
    return i * (L + 1) - (i * (i - 1)) // 2 + np.asarray(j)


def choose_level(points: np.ndarray, tris: np.ndarray, detail: float | None = None) -> int:
    """The lattice level of a mesh: its longest triangle edge over the detail length
    ``detail`` (stage units; default DETAIL_OF_DIAGONAL × the bounding-box diagonal),
    rounded up, in [1, MAX_LEVEL], lowered until the mesh holds at most MAX_NODES nodes.

    A fine mesh (edges shorter than the detail length) gets 1: its vertices already
    resolve the front, and it costs nothing."""
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tris = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    if len(P) == 0 or len(tris) == 0:
        return 1
    if detail is None:
        detail = DETAIL_OF_DIAGONAL * float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    if not detail > 0:
        return 1
    c = P[tris]
    edge = np.linalg.norm(c - np.roll(c, 1, axis=1), axis=2).max()
    L = int(np.clip(np.ceil(edge / detail - 1e-9), 1, MAX_LEVEL))
    while L > 1 and node_count(L) * len(tris) > MAX_NODES:
        L -= 1
    return L


def _locate(level: int, bary: np.ndarray):
    """(three node indices (N, 3), their weights (N, 3)) of the sub-triangle holding
    each barycentric point."""
    L = int(level)
    b = np.clip(np.asarray(bary, dtype=np.float64).reshape(-1, 3), 0.0, None)
    b = b / np.maximum(b.sum(axis=1, keepdims=True), 1e-300)
    u = b[:, 1] * L
    v = b[:, 2] * L
    i = np.clip(np.floor(u), 0, L - 1).astype(np.int64)
    j = np.clip(np.floor(v), 0, L - 1).astype(np.int64)
    j = np.minimum(j, L - 1 - i)                     # stay inside the triangle
    fu, fv = u - i, v - j
    upper = (fu + fv > 1.0) & (i + j < L - 1)
    n = np.empty((len(b), 3), dtype=np.int64)
    w = np.empty((len(b), 3))
    lo = ~upper
    n[lo, 0] = node_index(L, i[lo], j[lo])
    n[lo, 1] = node_index(L, i[lo] + 1, j[lo])
    n[lo, 2] = node_index(L, i[lo], j[lo] + 1)
    w[lo, 1] = fu[lo]
    w[lo, 2] = fv[lo]
    w[lo, 0] = 1.0 - fu[lo] - fv[lo]
    # upper sub-triangle (i+1, j+1), (i, j+1), (i+1, j)
    up = upper
    n[up, 0] = node_index(L, i[up] + 1, j[up] + 1)
    n[up, 1] = node_index(L, i[up], j[up] + 1)
    n[up, 2] = node_index(L, i[up] + 1, j[up])
    w[up, 0] = fu[up] + fv[up] - 1.0
    w[up, 1] = 1.0 - fu[up]
    w[up, 2] = 1.0 - fv[up]
    return n, np.clip(w, 0.0, 1.0)


@dataclass
class ArrivalLattice:
    """Arrival times on a level-``level`` lattice in every triangle.

    values: (T, K) with K = :func:`node_count` (level), in the time unit of the
    record (seconds inside the solvers, time codes in the output layer); +inf =
    never reached."""

    level: int
    values: np.ndarray

    @classmethod
    def from_vertices(cls, tris: np.ndarray, vertex_values: np.ndarray, level: int = 1) -> "ArrivalLattice":
        """The lattice of a per-vertex record, interpolated linearly (inf corners stay inf)."""
        tris = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
        v = np.asarray(vertex_values, dtype=np.float64)[tris]            # (T, 3)
        B = lattice_bary(level)
        with np.errstate(invalid="ignore"):
            out = np.where(np.isinf(v), 0.0, v) @ B.T
        anyinf = np.isinf(v).any(axis=1)
        if anyinf.any():
            # a node interpolates only the corners it has weight on
            hit = np.isinf(v)[:, None, :] & (B[None, :, :] > 0)
            out[hit.any(axis=2)] = np.inf
        return cls(int(level), out)

    @property
    def n_faces(self) -> int:
        return int(self.values.shape[0])

    def at(self, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Arrival at (face, barycentric) points, linear on the sub-triangles; inf if
        any node of the sub-triangle is inf."""
        face = np.asarray(face, dtype=np.int64).reshape(-1)
        if face.size == 0:
            return np.zeros(0)
        n, w = _locate(self.level, bary)
        vals = self.values[face[:, None], n]                             # (N, 3)
        anyinf = np.isinf(vals).any(axis=1)
        out = np.sum(np.where(np.isinf(vals), 0.0, vals) * w, axis=1)
        out[anyinf] = np.inf
        return out

    def face_range(self) -> tuple[np.ndarray, np.ndarray]:
        """((T,) min, (T,) max) of each face's nodes: every point of a face with
        finite max arrives between the two (computed once per values array)."""
        c = self.__dict__.get("_range")
        if c is None or c[0] is not self.values:
            c = (self.values, self.values.min(axis=1), self.values.max(axis=1))
            self.__dict__["_range"] = c
        return c[1], c[2]

    def converted(self, fn) -> "ArrivalLattice":
        """The same lattice with ``fn`` applied to the finite values (e.g. seconds → codes)."""
        v = self.values.copy()
        fin = np.isfinite(v)
        v[fin] = fn(v[fin])
        return ArrivalLattice(self.level, v)
