"""Instance groups (:class:`usdfire.render_model.InstanceGroup`) → Mitsuba
``shapegroup`` + ``instance`` entries of the scene dictionary.

Each prototype's meshes and shapes are built once, in the prototype's own space
(subdivided once by :func:`usdfire.render.scene.mesh_shape`), into one ``shapegroup``;
each copy is an ``instance`` referring to it with its prototype → world
matrix. Mitsuba traces instances through a two-level BVH, so the memory of a
layout grows with its unique geometry, not with its copies. The world bounds
are the prototype's bounds moved by every matrix (their corners).
"""
from __future__ import annotations

import numpy as np

import mitsuba as mi

from usdfire.render_model import InstanceGroup, MeshData, ShapeData


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def instance_entries(groups: list[InstanceGroup], build, prefix: str = "g"):
    """({key: shapegroup or instance}, world lo, world hi) of ``groups``; lo > hi when
    empty. ``build(record)`` → (Mitsuba shape or dict, (N, 3) points in the
    prototype's space) for a MeshData or ShapeData (:func:`usdfire.render.scene.shape_of`)."""
    out: dict = {}
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for gi, g in enumerate(groups):
        group = {"type": "shapegroup"}
        plo, phi = np.full(3, np.inf), np.full(3, -np.inf)
        for j, (_, item) in enumerate(g.prims):
            if not isinstance(item, (MeshData, ShapeData)):
                continue
            group[f"m{j:04d}"], P = build(item)
            plo, phi = np.minimum(plo, P.min(0)), np.maximum(phi, P.max(0))
        if len(group) == 1:
            continue
        gid = f"{prefix}{gi:04d}"
        out[gid] = group
        C = _corners(plo, phi)
        T = np.asarray(g.transforms, dtype=np.float64)
        W = np.einsum("kij,cj->kci", T[:, :3, :3], C) + T[:, None, :3, 3]
        lo, hi = np.minimum(lo, W.reshape(-1, 3).min(0)), np.maximum(hi, W.reshape(-1, 3).max(0))
        for k, M in enumerate(T):
            out[f"{gid}_i{k:06d}"] = {"type": "instance", "shapegroup": {"type": "ref", "id": gid},
                                      "to_world": mi.ScalarTransform4f(M.tolist())}
    return out, lo, hi
