"""Dense emissive/absorbing volumes that the layered-flame integrator composites.

This is the hand-off between the simulators' grids (smoke and heat from
``usdfire.fluid``, flame-particle splats and remaining material from
``usdfire.voxel``) and the integrator: each producer converts its grids to an
:class:`EmissiveVolume`, and the integrator ray-marches every volume of a frame
together with the flame field.

Units: positions in stage units; ``sigma_t`` is the extinction coefficient per
stage unit (≥ 0); ``albedo`` in [0, 1] is the single-scattering albedo;
``emission`` is emitted radiance per stage unit of path (linear RGB, ≥ 0), so a
ray through a cell of length ds gains ``T · emission · ds`` where T is the
transmittance so far. ``fire`` tells the renderer whether that emission is
fire (smoke's hot gas, flame particles: it goes to the EXR ``fire`` layer) or
light baked into remaining material (beauty only).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class EmissiveVolume:
    name: str                  #: e.g. "Smoke", "Particles", "Burn/Table"
    bbox_min: np.ndarray       #: (3,) world corner of the grid (cell faces, not centres)
    bbox_max: np.ndarray       #: (3,)
    sigma_t: np.ndarray        #: (nx, ny, nz) float32 extinction, 1 / stage unit
    albedo: np.ndarray         #: (nx, ny, nz, 3) or (3,) float32 in [0, 1]
    emission: np.ndarray       #: (nx, ny, nz, 3) float32 radiance per stage unit
    #: True when the emission is fire (hot gas, flame particles): it then goes
    #: to the ``fire`` layer too; False for light baked into material (beauty only)
    fire: bool = True

    def __post_init__(self) -> None:
        self.bbox_min = np.asarray(self.bbox_min, dtype=np.float64)
        self.bbox_max = np.asarray(self.bbox_max, dtype=np.float64)
        if self.sigma_t.ndim != 3:
            raise ValueError(f"{self.name}: sigma_t must be (nx, ny, nz), got {self.sigma_t.shape}")
        if self.emission.shape != self.sigma_t.shape + (3,):
            raise ValueError(f"{self.name}: emission must be {self.sigma_t.shape + (3,)}, "
                             f"got {self.emission.shape}")
        if np.any(self.bbox_max <= self.bbox_min):
            raise ValueError(f"{self.name}: empty bounding box {self.bbox_min}..{self.bbox_max}")
        if not (np.all(np.isfinite(self.sigma_t)) and np.all(np.isfinite(self.emission))):
            raise ValueError(f"{self.name}: non-finite values in the volume")
        if np.any(self.sigma_t < 0) or np.any(self.emission < 0):
            raise ValueError(f"{self.name}: sigma_t and emission must be >= 0")
