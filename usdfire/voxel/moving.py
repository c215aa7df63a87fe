"""The voxel fire's frame: the fuel's pose at the start, carried rigidly to the world.

A volume fuel on an animated transform (:class:`usdfire.model.RigidMotion`)
burns on a grid fixed to the fuel. The solver works in the start pose's world
coordinates (the *fuel frame*); :class:`FuelFrame` maps between that frame
and the world at time t:

* positions out: ``x_world = M(t) @ x`` (front points, particles);
* vectors: by the rotation part of ``M(t)`` (its 3x3, orthonormal for a rigid
  motion; a scaled transform keeps its scale);
* the wind the fuel sees is the world wind relative to the moving fuel,
  turned into the fuel frame: ``R(t)^T (u_world - v_fuel)``. The free stream
  of the lattice takes the fuel's velocity at the grid's centre (exact for a
  translating fuel; a spinning fuel's own rotation is not felt as a swirl);
  the local winds are read at the world positions of the fuel-frame points.
  Gravity and buoyancy keep the start pose's direction in the fuel frame
  (exact for translation; a fuel turning over keeps its flames rising along
  its own start "up");
* the ``Burn`` grids: a pure translation moves the grid's origin (exact, the
  VDB's own transform); a rotation resamples the grid trilinearly onto a
  world-axis grid of the same voxel size covering the posed box (the project's
  grids and their readers are axis-aligned), so a rotating fuel's burnt
  density is smoothed by one trilinear pass per written frame.

A static fuel has the identity frame: every map returns its input.
"""
from __future__ import annotations

from dataclasses import replace
from itertools import product

import numpy as np
from scipy.ndimage import map_coordinates

from usdfire.model import FuelVolume, Grid, RigidMotion

#: a rotation part within this of the identity (per entry) is a pure translation
TRANSLATION_ONLY = 1e-9


def shared_motion(volumes: list[FuelVolume]) -> RigidMotion | None:
    """The one rigid motion of the volume fuels (the reader refuses fuels that move
    differently, :mod:`usdfire.stage.rigid`), or None when they are all static."""
    moving = [v for v in volumes if v.motion is not None]
    if moving and len(moving) != len(volumes):
        raise ValueError(f"{moving[0].path}: moves while other volume fuels stand still; all "
                         "volume fuels burn on one grid that follows one rigid motion")
    return moving[0].motion if moving else None


class FuelFrame:
    """Maps of the fuel frame to the world at t seconds (identity when ``motion`` is None)."""

    def __init__(self, motion: RigidMotion | None):
        self.motion = motion

    def matrix(self, t: float) -> np.ndarray:
        return np.eye(4) if self.motion is None else self.motion.matrix_at(t)

    def to_world(self, x: np.ndarray, t: float) -> np.ndarray:
        """(N, 3) fuel-frame points -> world at t."""
        if self.motion is None:
            return x
        m = self.matrix(t)
        return np.asarray(x, float) @ m[:3, :3].T + m[:3, 3]

    def vec_to_world(self, v: np.ndarray, t: float) -> np.ndarray:
        return v if self.motion is None else np.asarray(v, float) @ self.matrix(t)[:3, :3].T

    def vec_to_frame(self, v: np.ndarray, t: float) -> np.ndarray:
        """World vectors (N, 3) or (3,) -> the fuel frame at t (the inverse linear part)."""
        if self.motion is None:
            return v
        return np.asarray(v, float) @ np.linalg.inv(self.matrix(t)[:3, :3]).T

    def velocity(self, x: np.ndarray, t: float) -> np.ndarray:
        """World velocity (stage units/s) of fuel-frame points x (N, 3) or (3,) at t."""
        x = np.asarray(x, float)
        if self.motion is None:
            return np.zeros_like(x)
        r = self.motion.rate_at(t)
        return x @ r[:3, :3].T + r[:3, 3]

    def relative_free_stream(self, u_world: np.ndarray, centre: np.ndarray, t: float) -> np.ndarray:
        """The free stream the fuel meets, in its frame: the world one less the
        fuel's velocity at ``centre`` (fuel frame), turned into the frame."""
        if self.motion is None:
            return u_world
        return self.vec_to_frame(np.asarray(u_world, float) - self.velocity(centre, t), t)

    def peak_relative_speed(self, times, u_world_at, centre: np.ndarray) -> float:
        """Largest |relative free stream| over ``times`` (u_world_at(t) -> (3,))."""
        return max([float(np.linalg.norm(self.relative_free_stream(u_world_at(t), centre, t)))
                    for t in times] + [0.0])

    def place_grid(self, g: Grid, t: float) -> Grid:
        """A fuel-frame grid placed in the world at t (see the module doc)."""
        if self.motion is None:
            return g
        m = self.matrix(t)
        a = m[:3, :3]
        if np.abs(a - np.eye(3)).max() <= TRANSLATION_ONLY:
            return replace(g, origin=np.asarray(g.origin, float) + m[:3, 3])
        h = float(g.voxel_size)
        n = np.array(g.data.shape[:3]) - 1
        corners = np.array(list(product(*[(0, s) for s in n])), float) * h + g.origin
        posed = corners @ a.T + m[:3, 3]
        lo = posed.min(axis=0)
        shape = tuple(int(s) for s in np.ceil((posed.max(axis=0) - lo) / h).astype(int) + 1)
        world = lo + np.indices(shape).reshape(3, -1).T * h
        inv = np.linalg.inv(m)
        src = ((world @ inv[:3, :3].T + inv[:3, 3]) - g.origin) / h
        data = map_coordinates(np.asarray(g.data, np.float64), src.T, order=1, mode="constant",
                               cval=0.0).reshape(shape)
        return replace(g, data=data.astype(np.float32), origin=lo)
