"""The voxel fire domain: every FuelVolume resampled onto one uniform grid.

* one axis-aligned grid of cubic voxels of size ``h`` (stage units), the
  smallest voxel size of the inputs, covering all volumes plus ``padding``
  voxels of air on each side (the LBM wind needs room around the object);
* densities are rescaled per volume so each volume's ``isovalue`` maps to
  :data:`ISO` = 0.5 (a linear scale keeps the isosurface), then resampled
  trilinearly (scipy) from the volume's own index space, any affine
  ``index_to_world`` allowed;
* combustible volumes add into ``material`` (what burns), non-combustible ones
  into ``inert`` (never changes); per-voxel fuel properties come from the
  combustible volume holding most material there (``owner``).

Mesh fuels burnt as volumes (``fire:fuel:voxelSize`` > 0) arrive here already
voxelised (:func:`usdfire.fields.voxelize.voxelize_mesh`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from itertools import product

import numpy as np
from scipy.ndimage import map_coordinates

from usdfire.model import FuelVolume, Grid

#: normalised isovalue of the domain's material fields
ISO = 0.5


def density_problem(density) -> str | None:
    """Why the voxel fire refuses a fuel's density grid, or None: ``usdfire check``
    asks this too, so what stops a run is found before it."""
    d = np.asarray(density)
    if d.ndim != 3 or min(d.shape) < 2:
        return f"must be a 3D grid of at least 2³ voxels, got shape {d.shape}"
    if not np.all(np.isfinite(d)) or d.min() < 0:
        return f"has negative or non-finite values (min {np.nanmin(d):g}; density is >= 0)"
    return None


def _check_volume(v: FuelVolume) -> None:
    why = density_problem(v.density)
    if why:
        raise ValueError(f"{v.path}: fire:fuel:densityField {why}")
    m = np.asarray(v.index_to_world, float)
    if m.shape != (4, 4) or abs(np.linalg.det(m[:3, :3])) < 1e-300:
        raise ValueError(f"{v.path}: index_to_world must be an invertible 4x4, got {m}")


@dataclass
class VoxelDomain:
    """Dense fields of the voxel fire, all (nx, ny, nz), voxel centres at origin + idx*h."""

    h: float
    origin: np.ndarray                 #: world position of voxel (0,0,0)'s centre
    material: np.ndarray               #: float32 combustible density, normalised (iso 0.5)
    inert: np.ndarray                  #: float32 non-combustible density, normalised
    owner: np.ndarray                  #: int16 index into ``volumes`` of the burning volume, -1
    burn_duration: np.ndarray          #: float32 seconds (inf where no fuel)
    fuel: np.ndarray                   #: float32 fuel term rho * O
    volumes: list[FuelVolume] = field(default_factory=list)
    share: list[np.ndarray] = field(default_factory=list)  #: per volume its resampled density

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.material.shape)

    def to_index(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x, float) - self.origin) / self.h

    def to_world(self, idx: np.ndarray) -> np.ndarray:
        return self.origin + np.asarray(idx, float) * self.h

    def solid(self) -> np.ndarray:
        """Voxels inside any material (the LBM's obstacles)."""
        return (self.material + self.inert) >= ISO

    def grid(self, data: np.ndarray) -> Grid:
        return Grid(data=np.asarray(data, np.float32), voxel_size=float(self.h),
                    origin=self.origin.copy())


def _corners(v: FuelVolume) -> np.ndarray:
    n = np.array(v.density.shape) - 1
    c = np.array(list(product(*[(0, s) for s in n])), float)
    m = np.asarray(v.index_to_world, float)
    return c @ m[:3, :3].T + m[:3, 3]


def build_domain(volumes: list[FuelVolume], padding: int | tuple = 6,
                 voxel_size: float | None = None) -> VoxelDomain:
    """Resample ``volumes`` onto one grid. padding: voxels of air per side
    (an int, or 3 (lo, hi) pairs per axis)."""
    if not volumes:
        raise ValueError("voxel fire: no FuelVolume given")
    for v in volumes:
        _check_volume(v)
    h = float(voxel_size) if voxel_size else float(min(v.voxel_size.min() for v in volumes))
    pts = np.concatenate([_corners(v) for v in volumes])
    pad = np.array([(padding, padding)] * 3 if np.isscalar(padding) else padding, float)
    lo = pts.min(0) - pad[:, 0] * h
    hi = pts.max(0) + pad[:, 1] * h
    shape = tuple(int(s) for s in np.ceil((hi - lo) / h).astype(int) + 1)
    idx = np.indices(shape).reshape(3, -1).T.astype(float)
    world = lo + idx * h
    material = np.zeros(shape, np.float32)
    inert = np.zeros(shape, np.float32)
    best = np.zeros(shape, np.float32)
    owner = np.full(shape, -1, np.int16)
    share = []
    for k, v in enumerate(volumes):
        inv = np.linalg.inv(np.asarray(v.index_to_world, float))
        src = world @ inv[:3, :3].T + inv[:3, 3]
        d = map_coordinates(np.asarray(v.density, np.float64) * (ISO / v.isovalue), src.T,
                            order=1, mode="constant", cval=0.0).reshape(shape).astype(np.float32)
        share.append(d)
        if v.combustible and v.fuel_density > 0:
            material += d
            take = d > best
            owner[take] = k
            best = np.maximum(best, d)
        else:
            inert += d
    burn = np.full(shape, np.inf, np.float32)
    fuel = np.zeros(shape, np.float32)
    for k, v in enumerate(volumes):
        m = owner == k
        burn[m] = v.burn_duration
        fuel[m] = v.fuel_density * v.oxygen
    return VoxelDomain(h=h, origin=lo, material=material, inert=inert, owner=owner,
                       burn_duration=burn, fuel=fuel, volumes=list(volumes), share=share)
