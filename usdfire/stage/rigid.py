"""Fuels over the run: what cannot move the way it does (:func:`motion_problems`), and
the rigid pose of volume fuels on animated transforms.

A volume fuel (a ``UsdVol.Volume`` fuel, or a mesh fuel burnt as a volume with
``fire:fuel:voxelSize`` > 0) is burnt by the voxel fire on a grid fixed to the
fuel: the fire runs in the fuel's pose at the start, and its outputs are
carried to the world by :class:`usdfire.model.RigidMotion` (start pose ->
world at each time), read here from the prim's local-to-world
(``ComputeLocalToWorldTransform``, every ancestor's animated ops included),
sampled like a transformed surface fuel (:data:`usdfire.stage.posed.SUBSAMPLES`
per frame, exact at the samples).

Refused, naming the prim: a voxelised mesh whose ``points`` are time-sampled
or skinned (it deforms), and volume fuels that move differently from each
other (all volume fuels of a simulation burn on one grid, which can follow one
rigid motion only). A deforming ``Volume`` (a VDB sequence: its density
field's ``filePath`` time-sampled) is refused by the geometry checks
(:mod:`usdfire.stage.validate_geometry`); a surface fuel whose topology changes
by :func:`motion_problems` (:func:`usdfire.stage.posed.topology_problem`).
"""
from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from usdfire import tokens as T
from usdfire.model import RigidMotion
from usdfire.stage.problems import Problem
from usdfire.stage.query import world_matrix

#: two volume fuels move together when their relative poses agree to this fraction of
#: a stage unit per matrix entry (float noise of composed transforms, not motion)
SAME_MOTION = 1e-9


def frame_codes(start: float, end: float) -> np.ndarray:
    """The written frames' time codes over [start, end]."""
    return start + np.arange(int(np.floor(end - start + 1e-9)) + 1, dtype=np.float64)


def relative_matrices(prim: Usd.Prim, codes: np.ndarray, start: float) -> np.ndarray:
    """(S, 4, 4): the start pose -> the pose at each code (column vectors)."""
    inv0 = np.linalg.inv(world_matrix(prim, start))
    return np.stack([world_matrix(prim, float(c)) @ inv0 for c in codes])


def read_rigid_motion(prim: Usd.Prim, start: float, end: float, fps: float) -> RigidMotion | None:
    """The rigid pose of a volume fuel over [start, end] (time codes), or None when static."""
    from usdfire.stage.posed import SUBSAMPLES, transform_animated

    if not transform_animated(prim):
        return None
    frames = frame_codes(start, end)
    codes = (frames[:-1, None] + np.arange(SUBSAMPLES)[None, :] / SUBSAMPLES).ravel()
    codes = np.r_[codes, frames[-1:]]
    return RigidMotion(kind="transformed", times=(codes - start) / float(fps),
                       matrices=relative_matrices(prim, codes, start))


def volume_motion_problems(volume_prims, start: float, end: float) -> list[Problem]:
    """Volume fuels that cannot move the way they do over [start, end] (see the module doc).

    ``volume_prims``: the fuels the voxel fire burns (Volume prims and meshes with
    ``fire:fuel:voxelSize`` > 0), in the order the reader takes them.
    """
    from usdfire.stage.posed import motion_kind, transform_animated

    out = []
    for prim in volume_prims:
        path = str(prim.GetPath())
        if prim.IsA(UsdGeom.Mesh):
            kind = motion_kind(prim)
            if kind in ("deforming", "skinned"):
                out.append(Problem(path, T.FUEL_VOXEL_SIZE, f"a {kind} mesh cannot be burnt as a "
                                   "volume (voxel fuels move only rigidly, with their transform); "
                                   "set it to 0 to burn its surface"))
    if out or not any(transform_animated(p) for p in volume_prims):
        return out
    codes = frame_codes(start, end)
    ref = None
    for prim in volume_prims:
        rel = relative_matrices(prim, codes, start)
        if ref is None:
            ref = (str(prim.GetPath()), rel)
            continue
        bad = np.flatnonzero(np.abs(rel - ref[1]).max(axis=(1, 2)) > SAME_MOTION)
        if bad.size:
            out.append(Problem(str(prim.GetPath()), "xformOpOrder",
                               f"moves differently from the volume fuel {ref[0]} (from frame "
                               f"{codes[bad[0]]:g}); all volume fuels burn on one voxel grid that "
                               "follows one rigid motion: give them the same animated parent, or "
                               "burn them in separate simulations"))
    return out


def motion_problems(fuel_prims, start: float, end: float) -> list[Problem]:
    """Fuels that cannot move the way they do over [start, end]: a mesh whose topology
    changes, and the volume fuels :func:`volume_motion_problems`
    refuses (deforming ones, ones moving differently from each other)."""
    from usdfire.stage.posed import topology_problem
    from usdfire.stage.typed import get

    out, volumes = [], []
    for prim in fuel_prims:
        path = str(prim.GetPath())
        if not prim.IsA(UsdGeom.Mesh):
            volumes.append(prim)
            continue
        bad = topology_problem(prim, start, end)
        if bad is not None:
            out.append(Problem(path, *bad))
            continue
        if float(get(prim, T.FUEL_VOXEL_SIZE) or 0.0) > 0:
            volumes.append(prim)
    return out + volume_motion_problems(volumes, start, end)
