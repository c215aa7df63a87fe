"""The burnt region inside each face, from the front polylines: the arrival lattice.

The front solver stamps arrival times on the mesh VERTICES; on a coarse mesh
(a floor of two triangles, a van roof of a few quads) the fire burns for
seconds before any vertex is reached. :class:`LatticeStamper` fills an
:class:`usdfire.fields.arrival.ArrivalLattice` from the front polylines
themselves, after every sub-step: every unreached lattice node of a face the
front lies on that is behind the front — its signed distance ``d = (x - p) . n``
to the nearest front vertex p in that face (outward normal n, in the surface)
is negative — gets the arrival

    T = t + d / s      (s: that front vertex's speed, clipped to [t_ignite, t]),

the planar extrapolation that is exact for a straight front at constant speed
and for a circle growing from its centre. A seed stamps the nodes inside its
first circle by their distance to the seed point. What the front passed
without a front vertex nearby (faces crossed between two sub-steps on a fine
mesh) is filled at the end from the per-vertex field
(:meth:`LatticeStamper.finish`), and the lattice's corner nodes are the
per-vertex record itself, so the two never disagree at a vertex.

The stamper takes plain arrays — the triangles, the points, and per front
vertex (position, face, outward normal, speed) — so it does not depend on how
the front solver stores its vertices. At level 1 (fine meshes,
:func:`usdfire.fields.arrival.choose_level`) it does nothing per step.
"""
from __future__ import annotations

import numpy as np
from usdfire.fields.arrival import ArrivalLattice, lattice_bary, node_count, node_index


class LatticeStamper:
    """Fills the arrival lattice of one mesh (seconds) from the front after each sub-step.

    tris (F, 3) consistently wound triangles, points (V, 3) stage units, adj
    (F, 3) edge neighbours (-1 on a border), level the lattice level (>= 1)."""

    def __init__(self, tris: np.ndarray, points: np.ndarray, adj: np.ndarray, level: int):
        self.tris = np.asarray(tris, dtype=np.int64)
        self.points = np.asarray(points, dtype=np.float64)
        self.adj = np.asarray(adj, dtype=np.int64)
        self.level = int(level)
        self.values = np.full((len(self.tris), node_count(self.level)), np.inf)
        self._bary = lattice_bary(self.level)
        self.t_floor = np.inf
        self.stamped = 0

    @property
    def active(self) -> bool:
        """True when the lattice holds more than the corners (level > 1)."""
        return self.level > 1

    def _nodes(self, faces: np.ndarray) -> np.ndarray:
        """(len(faces), K, 3) world positions of the nodes of ``faces``."""
        c = self.points[self.tris[faces]]                             # (n, 3, 3)
        return np.einsum("kc,ncd->nkd", self._bary, c)

    def seed(self, face: int, point: np.ndarray, radius: float, t_ignite: float, speed: float) -> None:
        """Stamp the nodes of ``face`` and its neighbours within ``radius`` of the seed
        ``point`` (stage units): T = t_ignite + r / speed (speed > 0, stage units/s)."""
        self.t_floor = min(self.t_floor, float(t_ignite))
        if not self.active or not speed > 0:
            return
        nb = self.adj[int(face)]
        faces = np.unique(np.r_[int(face), nb[nb >= 0]])
        x = self._nodes(faces)
        r = np.linalg.norm(x - np.asarray(point, dtype=np.float64), axis=2)
        T = t_ignite + r / speed
        inside = r <= radius
        sub = self.values[faces]
        sub[inside] = np.minimum(sub[inside], T[inside])
        self.values[faces] = sub

    def stamp(self, t: float, pos: np.ndarray, face: np.ndarray, normal: np.ndarray,
              speed: np.ndarray, ahead: bool = False) -> None:
        """Stamp the unreached nodes behind the front at time ``t`` (seconds).

        pos (n, 3) front vertices, face (n,) their faces, normal (n, 3) outward unit
        normals in the surface, speed (n,) stage units/s (0 = pinned).
        ``ahead`` (the last front of a run): also the nodes ahead of it in those faces,
        at the time the front would reach them (> t), so that the sub-triangles the
        last front cuts interpolate across it instead of counting as unreached."""
        if not self.active or len(face) == 0:
            return
        face = np.asarray(face, dtype=np.int64)
        K = self.values.shape[1]
        open_ = np.isinf(self.values[face])                          # (n, K)
        vi, ki = np.nonzero(open_)
        if vi.size == 0:
            return
        f = face[vi]
        # node positions of every front vertex's face at once (one matmul), then the open ones
        X = np.matmul(self._bary, np.take(self.points, self.tris[face], axis=0))   # (n, K, 3)
        X -= pos[:, None, :]
        r2 = np.einsum("nkd,nkd->nk", X, X)[vi, ki]
        # each open node takes the nearest front vertex lying in its face (one sort,
        # not a tree: the front is denser than the lattice, so every face it crosses
        # holds front vertices); key = node id + r2 scaled into [0, 0.5)
        g = f * K + ki
        order = np.argsort(g + 0.5 * r2 / (r2.max() + 1e-300))
        gs = g[order]
        first = order[np.r_[True, gs[1:] != gs[:-1]]]
        d = np.einsum("nkd,nd->nk", X, normal)[vi[first], ki[first]]
        sp = speed[vi[first]]
        behind = ((d < 0) | ahead) & (sp > 0)
        if not behind.any():
            return
        T = t + d[behind] / sp[behind]
        lo = self.t_floor if np.isfinite(self.t_floor) else -np.inf
        sel = first[behind]
        self.values[f[sel], ki[sel]] = np.clip(T, lo, np.inf if ahead else t)
        self.stamped += int(sel.size)

    def finish(self, vertex_arrival: np.ndarray, flipped: np.ndarray | None = None) -> ArrivalLattice:
        """The lattice (seconds) in the INPUT triangle order: corner nodes = the
        per-vertex record; nodes never stamped in faces whose corners were all
        reached interpolate the corners. ``flipped`` (F,) marks triangles whose
        winding the topology reversed (corners 1 and 2 swapped: node (i, j) is the
        input's (j, i))."""
        va = np.asarray(vertex_arrival, dtype=np.float64)
        from_v = ArrivalLattice.from_vertices(self.tris, va, self.level).values
        L = self.level
        v = from_v
        if self.active:
            v = self.values.copy()
            gap = np.isinf(v) & np.isfinite(from_v)
            v[gap] = from_v[gap]
            # (0, 0) is corner 0, (L, 0) corner 1 (the last node), (0, L) corner 2
            for k, idx in enumerate((0, node_count(L) - 1, L)):
                v[:, idx] = va[self.tris[:, k]]
        if flipped is not None and np.any(flipped):
            ij = np.rint(self._bary[:, 1:] * L).astype(np.int64)
            swap = node_index(L, ij[:, 1], ij[:, 0])
            v = v.copy()
            v[flipped] = v[flipped][:, swap]
        return ArrivalLattice(L, v)
