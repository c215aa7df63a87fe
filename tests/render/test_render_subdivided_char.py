"""The char of a subdivision surface follows the front read on its cage, without USD.

A coarse sphere cage (an 80-triangle icosphere, ``catmullClark``) carries an
arrival lattice of a circular front: T = 1 + d / SPEED time codes, d the chord
distance from the pole. The renderer draws its Loop refinement; the char edge of
the picture mesh must be where the cage's front is, at the closest cage point.
"""
from __future__ import annotations

import numpy as np
import trimesh

from usdfire.fields.arrival import ArrivalLattice, lattice_bary
from usdfire.render.picture_mesh import CHAR_COLOR, picture_mesh
from usdfire.render.subdivision import levels_for
from usdfire.render_model import MeshData, SurfaceColor

SPEED = 0.5          #: chord distance per time code
LEVEL = 8
POLE = np.array([0.0, 0.0, 1.0])


def _ball():
    ico = trimesh.creation.icosphere(subdivisions=1)
    P, tris = np.asarray(ico.vertices), np.asarray(ico.faces, dtype=np.int64)
    nodes = np.einsum("kc,tcd->tkd", lattice_bary(LEVEL), P[tris])      # (T, K, 3)
    lattice = 1.0 + np.linalg.norm(nodes - POLE, axis=2) / SPEED
    mesh = MeshData("/Ball", P, tris, np.eye(4), SurfaceColor(fallback=np.full((len(P), 3), 0.6)),
                    ignition=1.0 + np.linalg.norm(P - POLE, axis=1) / SPEED, burn_duration=6.0,
                    scheme="catmullClark", ignition_lattice=(LEVEL, lattice))
    return mesh, ico


def test_subdivided_char_edge_is_the_cage_front():
    """At time code 2 the front is at chord 0.5 from the pole. Every picture edge
    between a charred and an unburnt vertex has its midpoint's closest cage point at
    chord 0.5 ± 0.02 (edges split to 0.01 along the front, the lattice's
    interpolation of the cone ~h²/8r ≈ 2 mm at h = 0.08, so 0.02 leaves room)."""
    mesh, ico = _ball()
    assert levels_for(len(mesh.tris), mesh.scheme) == 2
    pm = picture_mesh(mesh, 2.0, 24.0, detail=0.01)
    charred = np.all(np.isclose(pm.color, CHAR_COLOR), axis=1)
    assert 0 < charred.sum() < len(charred)
    e = np.sort(np.concatenate([pm.tris[:, [0, 1]], pm.tris[:, [1, 2]], pm.tris[:, [2, 0]]]), axis=1)
    e = np.unique(e, axis=0)
    border = e[charred[e[:, 0]] != charred[e[:, 1]]]
    assert len(border) > 100                                  # a resolved circle
    mid = pm.points[border].mean(axis=1)
    closest, _, _ = trimesh.proximity.closest_point(ico, mid)
    chord = np.linalg.norm(closest - POLE, axis=1)
    assert np.abs(chord - 0.5).max() <= 0.02, np.abs(chord - 0.5).max()
    # the char goes all the way round: the border's azimuths cover the circle
    az = np.arctan2(mid[:, 1], mid[:, 0])
    assert np.histogram(az, bins=24, range=(-np.pi, np.pi))[0].min() > 0


def test_subdivided_char_keeps_smooth_refined_normals():
    """The front refinement interpolates the refined surface's smooth normals: on the
    refined ball they stay within 6° of the radial direction everywhere (the Loop
    surface of a coarse icosphere is round to a few per cent), charred or not."""
    mesh, _ = _ball()
    pm = picture_mesh(mesh, 2.0, 24.0, detail=0.01)
    radial = pm.points / np.linalg.norm(pm.points, axis=1, keepdims=True)
    cos = np.sum(pm.normals * radial, axis=1)
    assert cos.min() >= np.cos(np.radians(6.0)), np.degrees(np.arccos(cos.min()))
    assert pm.ember is not None and np.all(np.isfinite(pm.ember))


def test_cage_projection_is_the_closest_point():
    """The candidate search finds cage points no farther than trimesh's exact
    proximity query (to 1e-12 m, rounding) for the vertices of the Loop refinement
    and for points scattered 0.2 off the refined surface."""
    from usdfire.render.cage_arrival import CageArrival
    from usdfire.render.subdivision import refine

    mesh, ico = _ball()
    P2, _, _ = refine(mesh.points, mesh.tris, 2)
    rng = np.random.default_rng(5)
    q = np.vstack([P2, P2 * (1.0 + rng.uniform(-0.2, 0.2, (len(P2), 1)))])
    cage = CageArrival(mesh.points, mesh.tris, ArrivalLattice(LEVEL, mesh.ignition_lattice[1]))
    face, bary = cage.project(q)
    ours = np.einsum("nk,nkd->nd", bary, mesh.points[mesh.tris[face]])
    exact, _, _ = trimesh.proximity.closest_point(ico, q)
    d_ours = np.linalg.norm(ours - q, axis=1)
    d_exact = np.linalg.norm(exact - q, axis=1)
    assert np.all(d_ours <= d_exact + 1e-12), (d_ours - d_exact).max()
    assert np.all(bary >= -1e-9)
