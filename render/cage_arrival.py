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
closest point on the cage (trimesh's proximity query), where the cage's
lattice is read: the char is where the fire was in space, the front curve
projected onto the smooth surface, whose distance to the cage is small next
to the cage's faces.
"""
from __future__ import annotations

import numpy as np

from usdfire.fields.arrival import ArrivalLattice

#: arrival used in place of +inf (never), as in :mod:`render.char`
NEVER = 1e30


class CageArrival:
    """The arrival lattice of a triangulated cage, read at points near it.

    cage_points (V, 3) and cage_tris (F, 3) in the same space as the queries;
    lattice: F faces, time codes."""

    def __init__(self, cage_points, cage_tris, lattice: ArrivalLattice):
        import trimesh

        self.cage_points = np.asarray(cage_points, dtype=np.float64)
        self.cage_tris = np.asarray(cage_tris, dtype=np.int64)
        if lattice.n_faces != len(self.cage_tris):
            raise ValueError(f"lattice of {lattice.n_faces} faces for a cage of {len(self.cage_tris)}")
        self.lattice = lattice
        self._mesh = trimesh.Trimesh(self.cage_points, self.cage_tris, process=False)

    def project(self, points: np.ndarray):
        """(face (n,), barycentric (n, 3)) of the closest cage point of each point."""
        import trimesh

        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
        closest, _dist, face = trimesh.proximity.closest_point(self._mesh, points)
        face = np.asarray(face, dtype=np.int64)
        bary = trimesh.triangles.points_to_barycentric(self._mesh.triangles[face], closest)
        return face, bary

    def at(self, points: np.ndarray, with_face: bool = False):
        """Arrival (time codes, NEVER = never) at the closest cage point of each point;
        with ``with_face``, (arrival, cage face (n,))."""
        face, bary = self.project(points)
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
