"""Coarse occupancy grid for empty-space skipping in the layered-flame march.

A march sample contributes nothing (no emission, no extinction) where the
flame field I is below the lowest layer threshold θ_min and no emissive
volume covers the point. The baked field is trilinearly interpolated, so I at
a point never exceeds the largest of the 8 voxels around it: a fine voxel is
*live* when it or one of its 26 neighbours has I ≥ θ_min (a dilation by one
voxel), and a coarse cell of ``block``³ fine voxels is *occupied* when it
overlaps a live voxel or the bounding box of any volume. Samples in an
unoccupied cell are exactly zero, so the integrator can jump over the cell
without changing the image.

The grid also gives the bounding box of the occupied cells, which is usually
far smaller than the field's bounding box (that box holds every skeleton's
bounding volume, sized for the field cutoff, not for the visible isosurface).

Units: stage units. Numpy only (the integrator uploads ``occ`` to Dr.Jit).
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy.ndimage import binary_dilation


@dataclass
class OccupancyGrid:
    """``occ[i, j, k]`` (bool, shape ``dims``) for the cell
    ``lo + (i, j, k) * cell .. lo + (i+1, j+1, k+1) * cell``."""

    lo: np.ndarray           #: (3,) world corner of cell (0, 0, 0)
    cell: float              #: edge of a cubic cell, stage units (> 0)
    occ: np.ndarray          #: (nx, ny, nz) bool

    @property
    def dims(self) -> tuple[int, int, int]:
        return tuple(int(n) for n in self.occ.shape)

    @property
    def empty(self) -> bool:
        return not bool(self.occ.any())

    @property
    def fraction(self) -> float:
        """Fraction of occupied cells, in [0, 1]."""
        return float(self.occ.mean()) if self.occ.size else 0.0

    def occupied_bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """World box around every occupied cell, or None when nothing is occupied."""
        if self.empty:
            return None
        idx = np.argwhere(self.occ)
        return self.lo + idx.min(0) * self.cell, self.lo + (idx.max(0) + 1) * self.cell

    def flat(self) -> np.ndarray:
        """float32 0/1 array, x fastest (index = i + nx (j + ny k)), for a gather."""
        return np.ascontiguousarray(self.occ.transpose(2, 1, 0).ravel().astype(np.float32))


def _mark_small_boxes(occ: np.ndarray, lo: np.ndarray, cell: float, box_lo: np.ndarray,
                      box_hi: np.ndarray) -> None:
    """Mark the cells overlapping boxes no larger than one cell (each spans ≤ 2 cells per axis)."""
    if not len(box_lo):
        return
    dims = np.array(occ.shape)
    i0 = np.clip(np.floor((box_lo - lo) / cell).astype(np.int64), 0, dims - 1)
    i1 = np.clip(np.floor((box_hi - lo) / cell).astype(np.int64), 0, dims - 1)
    for pick in product((0, 1), repeat=3):
        ii = np.where(np.array(pick, bool), i1, i0)
        occ[ii[:, 0], ii[:, 1], ii[:, 2]] = True


def build_occupancy(bounds: tuple[np.ndarray, np.ndarray], field=None, threshold: float = 0.0,
                    volumes=(), block: int = 4, max_cells: int = 128 ** 3) -> OccupancyGrid:
    """Occupancy over ``bounds`` (the march box: world lo, hi).

    ``field``: a :class:`usdfire.render.field.BakedField` (or None); its voxels with
    I ≥ ``threshold`` (θ_min, field units) are live. ``volumes``: objects with
    ``bbox_min``/``bbox_max`` (whole boxes are occupied). ``block``: coarse cell
    edge in field voxels (≥ 1); without a field the cell is sized so that the
    grid has about ``max_cells`` cells. ``max_cells`` also caps the grid with a
    field (the cell grows).
    """
    lo = np.asarray(bounds[0], float)
    hi = np.asarray(bounds[1], float)
    ext = np.maximum(hi - lo, 1e-9)
    if block < 1:
        raise ValueError(f"occupancy block must be >= 1 voxel, got {block}")
    cell = float(block * field.voxel) if field is not None else float((np.prod(ext) / max_cells) ** (1 / 3))
    cell = max(cell, float((np.prod(ext) / max_cells) ** (1 / 3)))
    dims = np.maximum(np.ceil(ext / cell).astype(np.int64), 1)
    occ = np.zeros(tuple(int(d) for d in dims), bool)
    if field is not None:
        live = field.data[..., 0] >= threshold
        if live.any():
            live = binary_dilation(live, structure=np.ones((3, 3, 3), bool))
            idx = np.argwhere(live)
            v_lo = field.bbox_min + idx * field.voxel
            _mark_small_boxes(occ, lo, cell, v_lo, v_lo + field.voxel)
    for v in volumes:
        i0 = np.clip(np.floor((np.asarray(v.bbox_min) - lo) / cell).astype(np.int64), 0, dims - 1)
        i1 = np.clip(np.floor((np.asarray(v.bbox_max) - lo) / cell).astype(np.int64), 0, dims - 1)
        occ[i0[0]:i1[0] + 1, i0[1]:i1[1] + 1, i0[2]:i1[2] + 1] = True
    return OccupancyGrid(lo, cell, occ)
