"""A mesh record → the triangles Mitsuba draws: refined, smooth-shaded, charred, glowing.

Order of the steps (each in its own module):

1. subdivision cages are refined (:mod:`render.subdivision`);
2. shading normals (:mod:`render.shading_normals`): authored corner normals, or
   smooth normals split at the crease angle, or the refined surface's normals;
   vertices split where their corners' normals differ;
3. char and embers (:mod:`render.char`): the lattice sub-triangles and a
   refinement along the front at the frame's time, so the char edge is the
   front to within ``detail`` (stage units). On a refined subdivision surface
   every vertex and every midpoint of the front refinement reads the cage's
   arrival lattice at its closest point on the cage (:mod:`render.cage_arrival`),
   while positions and smooth normals are the refined surface's.

Returns plain arrays; :func:`render.scene.mesh_shape` makes the Mitsuba mesh.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfire.render.cage_arrival import CageArrival
from usdfire.render.char import NEVER, burn_look, burn_mesh
from usdfire.render.materials import colors_of
from usdfire.render.shading_normals import (CREASE_ANGLE_DEG, smooth_corner_normals,
                                            smooth_vertex_normals, split_by_corner_normals,
                                            transform_normals)
from usdfire.render.subdivision import SMOOTH_SCHEMES, refine_cage
from usdfire.fields.arrival import ArrivalLattice
from usdfire.render_model import MeshData

CHAR_COLOR = np.array([0.025, 0.02, 0.018])


@dataclass
class PictureMesh:
    """World-space triangles with per-vertex colour, unit normals and ember radiance."""

    points: np.ndarray          #: (N, 3) world positions
    tris: np.ndarray            #: (T, 3)
    color: np.ndarray           #: (N, 3) linear RGB in [0, 1]
    normals: np.ndarray         #: (N, 3) world unit normals
    ember: np.ndarray | None    #: (N, 3) emitted radiance, or None when nothing glows


def _xf(points: np.ndarray, M: np.ndarray) -> np.ndarray:
    return points @ M[:3, :3].T + M[:3, 3]


def _cage_arrival(mesh: MeshData) -> CageArrival:
    """The :class:`CageArrival` of a refined cage: its arrival lattice, or the
    per-vertex ignition time linear on the cage's triangles where none was written
    (fine cages)."""
    lat = mesh.ignition_lattice
    if lat is not None and np.asarray(lat[1]).shape[0] == len(mesh.tris):
        lattice = ArrivalLattice(int(lat[0]), np.asarray(lat[1], dtype=np.float64))
    else:
        lattice = ArrivalLattice.from_vertices(mesh.tris, mesh.ignition, 1)
    return CageArrival(mesh.points, mesh.tris, lattice)


def picture_mesh(mesh: MeshData, time: float, fps: float, detail: float = 0.0,
                 exposure: float = 0.0) -> PictureMesh:
    """The picture mesh of ``mesh`` at time code ``time`` (see the module doc)."""
    P, tris, M = mesh.points, mesh.tris, mesh.to_world
    color = colors_of(mesh.color, mesh.color_scope)
    textured = isinstance(color, tuple)
    attrs = {"st": color[1]} if textured else {"color": color}
    arrival = None if mesh.ignition is None else np.asarray(mesh.ignition, dtype=np.float64)
    P, tris, attrs = refine_cage(mesh.path, P, tris, mesh.scheme, attrs)
    refined = mesh.scheme in SMOOTH_SCHEMES and len(tris) != len(mesh.tris)
    cage = None
    if refined and arrival is not None:
        # the refined surface reads the cage's arrival where it is, not by its masks
        cage, arrival = _cage_arrival(mesh), None
    base = color[0].sample(attrs["st"]) if textured else attrs["color"]
    # shading normals, in the mesh's local space
    if refined:                      # a smooth limit surface: one normal per vertex
        src, N = np.arange(len(P)), smooth_vertex_normals(P, tris)
    else:
        cn = (mesh.corner_normals if mesh.corner_normals is not None
              else smooth_corner_normals(P, tris, CREASE_ANGLE_DEG))
        src, tris, N = split_by_corner_normals(tris, cn)
    P, base = P[src], base[src]
    if arrival is not None:
        arrival = arrival[src]
    lattice = None
    if mesh.ignition_lattice is not None and not refined:
        lattice = ArrivalLattice(int(mesh.ignition_lattice[0]), np.asarray(mesh.ignition_lattice[1]))
    ember = None
    if arrival is not None or lattice is not None or cage is not None:
        W, tris, T, P = burn_mesh(P, tris, arrival, lattice, float(time), detail, cage)
        if T is not None:
            base = W @ base
            N = W @ N
            N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-30)
            char, glow = burn_look(T, time, fps, mesh.burn_duration, exposure)
            base = base * (1.0 - char[:, None]) + CHAR_COLOR * char[:, None]
            ember = glow if np.any(glow > 0) else None
    return PictureMesh(_xf(P, M), np.asarray(tris, dtype=np.int64), np.clip(base, 0.0, 1.0),
                       transform_normals(N, M), ember)
