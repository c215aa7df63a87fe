"""Isosurface export: the flame surface I(x) = v as a triangle mesh.

As in Beaudoin et al., the search is restricted to skeleton neighbourhoods:
the field is baked only inside each skeleton's bounding volume
(:func:`usdfire.render.field.bake`), and ``skimage.measure.marching_cubes`` runs on
that grid; voxels outside every bounding volume hold 0 < v and produce no
triangles. The output sink writes the result per frame with
``sink.mesh("FlameSurface", time, points, faces)``.
"""
from __future__ import annotations

import numpy as np
from skimage.measure import marching_cubes

from usdfire.render.field import BakedField, FieldParams, FlameSkeletons, bake


def flame_isosurface(flames: FlameSkeletons, params: FieldParams | None = None, *,
                     voxel: float | None = None, max_voxels: int = 4_000_000,
                     baked: BakedField | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Points (P, 3) float64 world/stage units and faces (F, 3) int64 of I = v.

    Empty arrays when there are no flames or the field never reaches v.
    The grid is padded by one voxel of zeros so every surface is closed.
    """
    prm = params or FieldParams()
    b = baked or bake(flames, prm, voxel=voxel, max_voxels=max_voxels)
    if b.empty or b.data[..., 0].max() < prm.isovalue:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    vol = np.pad(b.data[..., 0], 1)
    verts, faces, _, _ = marching_cubes(vol, level=prm.isovalue, spacing=(b.voxel,) * 3,
                                        allow_degenerate=False)
    # voxel (i,j,k) of the padded grid is centred at bbox_min + (i - 1 + 0.5) h
    pts = verts + (b.bbox_min - 0.5 * b.voxel)
    return pts.astype(np.float64), faces.astype(np.int64)
