"""Arrival time on a refined subdivision surface, read on its control cage.

The fronts run on the authored cage, and the arrival lattice
(:mod:`usdfire.fields.arrival`) lives in the cage's triangles. The renderer
draws a Loop refinement of the cage (:mod:`render.subdivision`). Interpolating
the per-vertex arrival with the subdivision masks smooths the arrival itself,
and even the refinement's own parametric correspondence with the cage does not
keep places: Loop's masks slide vertices inside the surface (on a flat quad the
boundary shrinks and the interior stretches), so a round front read through it
draws an oval char.

So every point of the refined surface (its vertices, and every midpoint of the
front refinement, :func:`render.char.refine_front`) takes the arrival at its
closest point on the cage (:meth:`CageArrival.project`), where the cage's
lattice is read: the char is where the fire was in space, the front curve
projected onto the smooth surface, whose distance to the cage is small next
to the cage's faces.
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np

from usdfire.fields.arrival import ArrivalLattice
from usdfire.render.subdivision import CACHE_SIZE, array_digest

#: arrival used in place of +inf (never), as in :mod:`render.char`
NEVER = 1e30
#: cage faces with the nearest centroids tried per point (besides those around the
#: nearest cage vertex) when looking for its closest cage point
CANDIDATES = 8
#: (point, candidate triangle) pairs measured at once (~200 bytes each while measured)
MAX_PAIRS = 1_000_000

#: projections of refined vertices kept between frames (the cage and its refinement
#: are the same every frame of a still mesh; only the front's midpoints change)
_cache: "OrderedDict[tuple, tuple]" = OrderedDict()


class CageArrival:
    """The arrival lattice of a triangulated cage, read at points near it.

    cage_points (V, 3) and cage_tris (F, 3) in the same space as the queries;
    lattice: F faces, time codes."""

    def __init__(self, cage_points, cage_tris, lattice: ArrivalLattice):
        from scipy.spatial import cKDTree

        self.cage_points = np.asarray(cage_points, dtype=np.float64)
        self.cage_tris = np.asarray(cage_tris, dtype=np.int64)
        if lattice.n_faces != len(self.cage_tris):
            raise ValueError(f"lattice of {lattice.n_faces} faces for a cage of {len(self.cage_tris)}")
        self.lattice = lattice
        self._corners = self.cage_points[self.cage_tris]                 # (F, 3, 3)
        self._centroids = cKDTree(self._corners.mean(axis=1))
        self._vertices = cKDTree(self.cage_points)
        # faces around each cage vertex, padded with -1
        F = len(self.cage_tris)
        v = self.cage_tris.reshape(-1)
        order = np.argsort(v, kind="stable")
        counts = np.bincount(v, minlength=len(self.cage_points))
        start = np.r_[0, np.cumsum(counts)[:-1]]
        rank = np.arange(v.size) - np.repeat(start, counts)
        self._ring = np.full((len(self.cage_points), max(int(counts.max(initial=1)), 1)), -1, np.int64)
        self._ring[v[order], rank] = np.arange(3 * F)[order] // 3

    def project(self, points: np.ndarray):
        """(face (n,), barycentric (n, 3)) of the closest cage point of each point.

        The candidates are the CANDIDATES faces with the nearest centroids and the
        faces around the nearest cage vertex (trimesh's exact query walks an R-tree
        per point, ~100 µs each: too slow for every frame), then trimesh's vectorised
        point-triangle distance picks the closest."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
        # a bounded number of (point, triangle) pairs at once: a pole of high valence
        # gives every nearby point many candidates
        step = max(1, MAX_PAIRS // (CANDIDATES + self._ring.shape[1]))
        parts = [self._project(points[i:i + step]) for i in range(0, len(points), step)]
        return np.concatenate([f for f, _ in parts]), np.concatenate([b for _, b in parts])

    def _project(self, points: np.ndarray):
        import trimesh

        k = min(CANDIDATES, len(self.cage_tris))
        _, near = self._centroids.query(points, k=k)
        _, vert = self._vertices.query(points, k=1)
        cand = np.concatenate([np.asarray(near).reshape(len(points), k), self._ring[vert]], axis=1)
        cand = np.where(cand < 0, cand[:, :1], cand)
        n, m = cand.shape
        q = np.repeat(points, m, axis=0)
        cp = trimesh.triangles.closest_point(self._corners[cand.reshape(-1)], q)
        d = np.einsum("ij,ij->i", cp - q, cp - q).reshape(n, m)
        best = np.argmin(d, axis=1)
        face = cand[np.arange(n), best]
        closest = cp.reshape(n, m, 3)[np.arange(n), best]
        bary = trimesh.triangles.points_to_barycentric(self._corners[face], closest)
        return face, bary

    def cached_project(self, points: np.ndarray):
        """:meth:`project`, remembered on the content of the cage and the points."""
        points = np.asarray(points, dtype=np.float64)
        key = (array_digest(self.cage_points), array_digest(self.cage_tris), array_digest(points))
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
        out = _cache[key] = self.project(points)
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
        return out

    def at(self, points: np.ndarray, with_face: bool = False, cached: bool = False):
        """Arrival (time codes, NEVER = never) at the closest cage point of each point;
        with ``with_face``, (arrival, cage face (n,)); ``cached``: projections kept
        between calls (:meth:`cached_project`, for the refined vertices)."""
        face, bary = self.cached_project(points) if cached else self.project(points)
        t = self.lattice.at(face, bary) if len(face) else np.zeros(0)
        t = np.where(np.isfinite(t), t, NEVER)
        return (t, face) if with_face else t

    def band(self, time: float, vertex_face: np.ndarray, tris: np.ndarray) -> np.ndarray:
        """(T,) the edge length above which a triangle is split whatever its corners'
        arrivals say: the lattice spacing (the cage face's longest edge / L) where a
        corner projects (``vertex_face``, from :meth:`at`) into a cage face the front
        crosses at ``time`` (it may cross there between the corners), inf elsewhere."""
        lo, hi = self.lattice.face_range()
        c = self.cage_points[self.cage_tris]
        edge = np.linalg.norm(c - np.roll(c, 1, axis=1), axis=2).max(axis=1)
        spacing = np.where((lo <= time) & (hi > time), edge / max(self.lattice.level, 1), np.inf)
        return spacing[np.asarray(vertex_face, dtype=np.int64)][np.asarray(tris, dtype=np.int64)].min(axis=1)
