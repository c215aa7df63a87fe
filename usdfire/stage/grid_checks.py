"""A fuel VDB's values checked by the solver's own rule, so ``check`` refuses what ``simulate`` would.

:func:`usdfire.voxel.domain.density_problem` is the voxel fire's rule for a
density grid (3D, finite, >= 0); :func:`fuel_grid_problems` asks it about the
grid as :func:`usdfire.stage.read.read_volume` will hand it over, and says the
answer with the field prim, the file and the grid.
"""
from __future__ import annotations

from usdfire.stage import files
from usdfire.stage.problems import Problem, StageError
from usdfire.voxel.domain import density_problem


def fuel_grid_problems(path: str, field: str, grid: str) -> list[Problem]:
    """Problems of grid ``grid`` of the VDB ``path`` (the ``filePath`` of the field prim
    ``field``) as a fuel's density; [] when the voxel fire takes it."""
    try:
        g = files.read_vdb_grid(path, field, "filePath", grid)
    except StageError as exc:
        return exc.problems
    why = density_problem(g.data)
    return [Problem(field, "filePath", f"the grid {grid!r} of {path} {why}: the voxel fire refuses it")] if why else []
