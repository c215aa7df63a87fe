"""The voxel fire's fuel frame (usdfire.voxel.moving): rigid poses to the world and back."""
from __future__ import annotations

import numpy as np

from usdfire.model import Grid, RigidMotion
from usdfire.voxel.moving import FuelFrame


def _turn_and_move(deg: float, shift) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    m = np.eye(4)
    m[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    m[:3, 3] = shift
    return m


def test_a_fuel_carried_through_still_air_meets_a_head_wind():
    """Translating at 2 units/s along x: the free stream in its frame is -2 x (exact:
    a linear motion's rate is its velocity)."""
    mot = RigidMotion("transformed", np.array([0.0, 1.0]),
                      np.stack([np.eye(4), _turn_and_move(0, (2.0, 0, 0))]))
    fr = FuelFrame(mot)
    np.testing.assert_allclose(fr.relative_free_stream(np.zeros(3), np.zeros(3), 0.5), [-2, 0, 0])
    np.testing.assert_allclose(fr.to_world(np.array([[1.0, 0, 0]]), 0.5), [[2.0, 0, 0]])


def test_grids_follow_the_pose():
    """A translation moves the origin (exact); a 90 degree turn resamples the grid onto
    world axes, where one hot voxel lands on its turned position (1e-6: float32 data
    resampled at integer positions is exact up to rounding of the indices)."""
    data = np.zeros((4, 3, 2), np.float32)
    data[3, 0, 1] = 1.0
    g = Grid(data=data, voxel_size=0.5, origin=np.array([1.0, 0.0, 0.0]))
    moved = FuelFrame(RigidMotion("transformed", np.array([0.0]),
                                  _turn_and_move(0, (0, 3, 0))[None])).place_grid(g, 0.0)
    assert moved.data is g.data and np.allclose(moved.origin, [1, 3, 0])
    m = _turn_and_move(90, (0, 0, 0))
    turned = FuelFrame(RigidMotion("transformed", np.array([0.0]), m[None])).place_grid(g, 0.0)
    hot = g.origin + np.array([3, 0, 1]) * 0.5
    want = m[:3, :3] @ hot
    idx = np.argwhere(turned.data > 0.5)
    assert len(idx) == 1
    np.testing.assert_allclose(turned.origin + idx[0] * 0.5, want, atol=1e-6)
    assert abs(turned.data.sum() - 1.0) < 1e-6
