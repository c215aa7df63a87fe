"""A watertight triangle mesh -> dense fractional occupancy on a voxel grid
(trimesh voxels ``supersample`` times finer, block-averaged).

Used for mesh fuels burnt as volumes (``fire:fuel:voxelSize`` > 0, by the stage
reader) and for the flames' collider (the fuels as one solid).
"""
from __future__ import annotations

import numpy as np
import trimesh


def voxelize_mesh(vertices: np.ndarray, faces: np.ndarray, pitch: float,
                  padding: int = 2, supersample: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Fractional occupancy of a watertight mesh: (density (nx,ny,nz) in [0,1],
    index_to_world (4,4)), voxel size ``pitch`` (stage units).

    trimesh voxelizes the mesh ``supersample`` times finer (surface voxels, then
    a fill of the inside); each voxel holds the mean of its ``supersample``³
    fine voxels, those crossed by the surface counting one half. So the density
    ramps from 0 to 1 across the surface and its 0.5 isosurface lies within a
    fine voxel of the mesh (a 0/1 grid puts it on voxel faces, a staircase).
    ``padding`` voxels of air are added on every side.
    """
    if not pitch > 0 or int(supersample) < 1:
        raise ValueError(f"voxelize_mesh: pitch must be > 0 and supersample >= 1, got "
                         f"{pitch}, {supersample}")
    ss = int(supersample)
    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
    if not mesh.is_watertight:
        raise ValueError("voxelize_mesh: the mesh is not watertight (inside is undefined)")
    shell = mesh.voxelized(pitch=pitch / ss)
    surface = shell.matrix.astype(np.float32)
    filled = shell.copy().fill().matrix.astype(np.float32)
    fine = filled - 0.5 * surface                  # inside 1, surface-crossed 1/2, outside 0
    pad = [(0, (-n) % ss) for n in fine.shape]
    fine = np.pad(fine, pad)
    nx, ny, nz = (n // ss for n in fine.shape)
    density = fine.reshape(nx, ss, ny, ss, nz, ss).mean(axis=(1, 3, 5))
    density = np.pad(density, padding)
    # fine voxel (0,0,0) is centred at shell.transform's translation; coarse voxel
    # (0,0,0) is the centre of the first ss³ block, moved out by the padding
    origin = np.asarray(shell.transform, float)[:3, 3] + 0.5 * (ss - 1) * pitch / ss - padding * pitch
    m = np.eye(4)
    m[:3, :3] *= pitch
    m[:3, 3] = origin
    return np.ascontiguousarray(density, dtype=np.float32), m
