"""Flames against the fuel they burn on: a signed distance field the skeletons stay out of.

Beaudoin et al. grow a flame along the wind, s_i = s_{i−1} + (l/n)·V̂(s_{i−1}).
On the underside of an object the buoyant wind points into it, so the chain
would pass through the mesh. A :class:`Collider` holds the signed distance
φ(x) to the closed fuel meshes (stage units, > 0 outside) on a grid. A new
particle that lands inside (φ < 0) is moved out along ∇φ to φ = ``margin``,
and the segment from the previous particle is then turned towards it at its
old length l/n (:meth:`Collider.slide`): the flame creeps along the surface,
as flames lick up the side of a log, and its arc length stays exactly l(t).

φ comes from the voxel fire's own tools: the meshes' fractional occupancy
(:func:`usdfire.fields.voxelize.voxelize_mesh`) and the shell + fast-marching
distance (:func:`usdfire.fields.distance.compute_distance`). Only watertight
meshes take part (an open sheet has no inside). φ is sampled trilinearly with
the interpolant's own gradient; the numpy functions here and the Dr.Jit
kernel (:mod:`usdfire.flames.kernels`) evaluate the same formulas in float64.
Outside the grid there is no collision.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdfire.model import FuelMesh

#: grid cells along the largest extent of the meshes' bounding box
CELLS_ACROSS: int = 48
#: voxels of air padded around the meshes (flames near the surface stay on the grid)
PADDING: int = 3
#: push-out and re-length passes per segment (:meth:`Collider.slide`)
SLIDE_PASSES: int = 2


@dataclass
class Collider:
    """φ on a grid: ``phi[i, j, k]`` at ``origin + (i, j, k)·h``; > 0 outside (stage units)."""

    phi: np.ndarray            #: (nx, ny, nz) float64, stage units
    origin: np.ndarray         #: (3,) world position of sample (0, 0, 0)
    h: float                   #: grid spacing, stage units
    margin: float              #: a particle found inside is moved out to φ = margin, stage units
    #: the grid as Dr.Jit arrays, made by :mod:`usdfire.flames.kernels` on first use
    dr_data: object = field(default=None, repr=False, compare=False)

    def sample(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """φ (N,), ∇φ (N, 3) of the trilinear interpolant, and (N,) on-grid mask at x (N, 3)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
        shape = np.array(self.phi.shape)
        u = (x - self.origin) / self.h
        on = np.all((u >= 0) & (u <= shape - 1), axis=1)
        i0 = np.clip(np.floor(u), 0, shape - 2).astype(np.int64)
        f = np.clip(u - i0, 0.0, 1.0)
        val = np.zeros(x.shape[0])
        grad = np.zeros((x.shape[0], 3))
        for c in range(8):
            o = np.array([(c >> 2) & 1, (c >> 1) & 1, c & 1])
            wa = np.where(o == 1, f, 1.0 - f)                    # (N, 3) per-axis weights
            da = np.where(o == 1, 1.0, -1.0)                     # their derivatives
            v = self.phi[i0[:, 0] + o[0], i0[:, 1] + o[1], i0[:, 2] + o[2]]
            w = wa[:, 0] * wa[:, 1] * wa[:, 2]
            val += w * v
            grad[:, 0] += da[0] * wa[:, 1] * wa[:, 2] * v
            grad[:, 1] += wa[:, 0] * da[1] * wa[:, 2] * v
            grad[:, 2] += wa[:, 0] * wa[:, 1] * da[2] * v
        return val, grad / self.h, on

    def push_out(self, x: np.ndarray) -> np.ndarray:
        """x (N, 3) moved along ∇φ to φ = margin where inside (φ < 0); a copy."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
        phi, g, on = self.sample(x)
        gn = np.linalg.norm(g, axis=1)
        hit = on & (phi < 0.0) & (gn > 1e-12)
        out = x.copy()
        out[hit] += ((self.margin - phi[hit]) / gn[hit])[:, None] * g[hit]
        return out

    def slide(self, prev: np.ndarray, new: np.ndarray, step: np.ndarray) -> np.ndarray:
        """The segment prev → new (N, 3) after collision, :data:`SLIDE_PASSES` times:
        new ← prev + step·(p − prev)/|p − prev| with p = :meth:`push_out` (new), so
        its length stays ``step`` (N,) or (N, 1) stage units.

        One pass can leave the end inside where the pushed-out point lies closer
        to prev than ``step``; the second brings the deepest end on the ball of
        the tests from 1.4 h to 0.67 h inside (0.45 h of it the grid's error).
        """
        step = np.asarray(step, dtype=np.float64).reshape(-1, 1)
        for _ in range(SLIDE_PASSES):
            p = self.push_out(new)
            d = p - prev
            dn = np.linalg.norm(d, axis=1, keepdims=True)
            new = np.where(dn > 1e-12, prev + step * d / np.where(dn > 1e-12, dn, 1.0), p)
        return new


def build_collider(fuels: list[FuelMesh], cells: int = CELLS_ACROSS) -> Collider | None:
    """The collider of the watertight meshes among ``fuels`` (None when there are none).

    Spacing h = (largest bounding-box extent) / ``cells``; margin h/4.
    """
    import trimesh

    from usdfire.fields.distance import compute_distance
    from usdfire.fields.voxelize import voxelize_mesh

    meshes = [trimesh.Trimesh(f.points, f.faces, process=False) for f in fuels if f.faces.shape[0]]
    closed = [m for m in meshes if m.is_watertight]
    if not closed:
        return None
    union = trimesh.util.concatenate(closed)
    h = float(np.ptp(union.vertices, axis=0).max()) / int(cells)
    if not h > 0:
        return None
    occupancy, m = voxelize_mesh(union.vertices, union.faces, h, padding=PADDING, supersample=2)
    dist = compute_distance(occupancy, 0.5, h)           # > 0 inside
    return Collider(phi=-dist.D, origin=m[:3, 3].copy(), h=h, margin=0.25 * h)
