"""A moving fuel's surface as the front solver sees it: the start pose it walks on,
the pose at any time it is measured and drawn on.

The front of a moving fuel lives on the topology: each front vertex is a face of
the start pose (``MeshTopology``) and a point in it, i.e. (face, barycentric
coordinates) λ. At time t the same λ on the posed triangle (corners P_j(t) from
:class:`usdfire.model.MeshMotion`) is where the front is in the world, so the
front rides the surface as it translates, rotates, deforms or is skinned.

Speed on the posed surface. Per face the map from the start pose to the pose at
t is affine, J = Σ_j P_j ∇λ_j. A front vertex moving along the start-pose
outward normal m has tangent τ = N × m; on the pose its tangent is Jτ, its
outward normal n = unit(Jτ × N_t) (N_t the posed face normal), its position
x = Σ λ_j P_j and the surface moves at u = Σ λ_j U_j (vertex velocities). The
speed law (:mod:`usdfire.fields.speed`) is evaluated with x, n, the slope of n
and the wind relative to the surface, w − u; a step δ along m on the start pose
advances the posed front by (Jm · n) δ along n, so the start-pose speed is
s_t / (Jm · n). For a rigid motion J is a rotation and the stretch is 1.
"""
from __future__ import annotations

import numpy as np

from usdfire.model import MeshMotion
from usdfire.surface.topology import MeshTopology
from usdfire.surface.vectors import unit

#: smallest stretch (Jm . n) a step is divided by (a face folded flat by the pose)
MIN_STRETCH = 1e-3


class PosedSurface:
    """The pose of a moving fuel over time, queried by (face, start-pose point)."""

    def __init__(self, topo: MeshTopology, motion: MeshMotion):
        if motion.points.shape[1] != topo.n_vertices:
            raise ValueError(f"{motion.points.shape[1]} posed points for a mesh of "
                             f"{topo.n_vertices} vertices")
        self.topo = topo
        self.motion = motion
        self._t = None
        self._P = self._U = None

    def _at(self, t: float):
        if self._t != t:
            self._t = t
            self._P = self.motion.points_at(t)
            self._U = self.motion.velocity_at(t)
        return self._P, self._U

    def barycentric(self, face: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """(N, 3) λ of start-pose points ``pos`` in ``face`` (sum 1; not clipped: a point
        the walk left a round-off outside its face keeps its place, which makes a rigid
        motion exact)."""
        return self.topo.barycentric(face, pos)

    def place(self, face: np.ndarray, pos: np.ndarray, t: float) -> np.ndarray:
        """(N, 3) world positions at ``t`` seconds of start-pose points (face, pos)."""
        P, _ = self._at(float(t))
        lam = self.barycentric(face, pos)
        return np.einsum("nk,nkd->nd", lam, P[self.topo.tri[face]])

    def speed_terms(self, face: np.ndarray, pos: np.ndarray, dirs: np.ndarray, t: float):
        """(x, n, stretch, u) on the pose at ``t`` for start-pose points moving along
        ``dirs`` (see the module doc): positions (N, 3), unit outward normals (N, 3),
        stretch (N,) >= MIN_STRETCH, surface velocities (N, 3)."""
        P, U = self._at(float(t))
        topo = self.topo
        face = np.asarray(face)
        corners = P[topo.tri[face]]                        # (N, 3, 3)
        lam = self.barycentric(face, pos)
        x = np.einsum("nk,nkd->nd", lam, corners)
        u = np.einsum("nk,nkd->nd", lam, U[topo.tri[face]])
        grad = topo.grad[face]                             # (N, 3, 3): dλ_j = grad_j . d
        N0 = topo.normal[face]
        tau = np.cross(N0, dirs)
        Jtau = np.einsum("nk,nkd->nd", np.einsum("nkd,nd->nk", grad, tau), corners)
        Jm = np.einsum("nk,nkd->nd", np.einsum("nkd,nd->nk", grad, dirs), corners)
        Nt = unit(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
        n = unit(np.cross(Jtau, Nt))
        stretch = np.maximum(np.einsum("nd,nd->n", Jm, n), MIN_STRETCH)
        return x, n, stretch, u
