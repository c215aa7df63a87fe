"""Bounds on what a simulation may ask for: checked by ``usdfire check`` before any work.

Each limit keeps a run bounded in time and memory, and each is far outside what
a real shot needs; a stage past one is refused with the prim, the attribute,
the value and the bound. No ``pxr`` here: :mod:`usdfire.stage.validate` and
:mod:`usdfire.preflight` apply them.
"""
from __future__ import annotations

#: timeCodesPerSecond (frames per second) must lie in this closed range
TIME_CODES_PER_SECOND = (1.0, 1000.0)
#: most frames one simulation may write (fire:endTime - fire:startTime + 1)
MAX_FRAMES = 100_000
#: flames: sub-steps are at most min(1/fps, lifetime/8) s; at most this many per frame
#: (so fire:flames:lifetime >= 8 / (fps * MAX_FLAME_SUBSTEPS_PER_FRAME))
MAX_FLAME_SUBSTEPS_PER_FRAME = 64
#: flames pre-roll 1.2 lifetimes before the first frame: at most this many frames' worth
#: (so fire:flames:lifetime <= MAX_FLAME_PREROLL_FRAMES / (1.2 * fps))
MAX_FLAME_PREROLL_FRAMES = 10_000
#: fire:spread:speed, m/s (the fastest wildfires spread at a few m/s)
MAX_SPREAD_SPEED = 1000.0
#: fire:fuel:density and fire:fuel:oxygen (and their primvars): dimensionless factors
MAX_FUEL_FACTOR = 1.0e3
#: largest and smallest magnitude of a world-space length accepted on fuels (metres):
#: a fuel smaller than MIN_FUEL_EXTENT_M across, or farther than MAX_COORDINATE_M from the
#: origin, is refused (transform or units error)
MIN_FUEL_EXTENT_M = 1.0e-6
MAX_COORDINATE_M = 1.0e7
#: fire:fuel:voxelSize: at least this many voxels across the mesh's largest extent
MIN_VOXELS_ACROSS = 2
#: most voxels of one dense grid (voxel-fire domain, voxelized mesh, input VDB's active box,
#: fluid grid): 1024^3. Memory is checked separately against what the machine has.
MAX_GRID_VOXELS = 1024 ** 3
#: sub-steps per frame, as the solvers cap them (documented here, enforced there)
SURFACE_MAX_SUBSTEPS_PER_FRAME = 100_000
VOXEL_MAX_SUBSTEPS_PER_FRAME = 16
FLUID_MAX_SUBSTEPS_PER_FRAME = 8
