"""The fluid grid: a MAC (staggered) grid over an axis-aligned world box.

Layout (Harlow & Welch MAC grid, the discretisation the projection is exact on):

* ``shape = (nx, ny, nz)`` cells of uniform size ``h`` (stage units); the box is
  ``[lo, lo + shape * h]`` in world space.
* Cell-centred scalars (smoke density, temperature, pressure): sample
  ``(i, j, k)`` sits at ``lo + (i + 0.5, j + 0.5, k + 0.5) * h``.
* Face velocities: component ``c`` sample ``(i, j, k)`` sits on the *lower*
  face of cell ``(i, j, k)`` along axis ``c`` (e.g. ``u[i, j, k]`` at
  ``lo + (i, j + 0.5, k + 0.5) * h``). Every component is stored with the
  cell shape; the upper face ``i = nx`` is the wrap of ``i = 0`` (periodic)
  or a wall with zero normal velocity (fixed), so it need not be stored.
* Storage: flat Dr.Jit ``Float`` arrays in numpy C order,
  ``index = (i * ny + j) * nz + k``, so ``np.array(a).reshape(shape)`` is the
  ``(nx, ny, nz)`` field.

Boundaries (``fire:fluid:boundary``):

* ``"fixed"``: closed box, **free-slip** walls: normal velocity zero on the
  walls, tangential velocity with zero normal gradient; scalars and pressure
  have zero normal gradient (nothing flows through a wall).
* ``"periodic"``: every axis wraps.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfire import tokens as T
from usdfire.model import Grid

#: the boundary tokens of ``fire:fluid:boundary`` (spelled once, in the tokens)
BOUNDARIES = T.FLUID_BOUNDARIES


@dataclass(frozen=True)
class FluidGrid:
    """Geometry of the fluid domain (no field data)."""

    shape: tuple[int, int, int]   #: cells per axis, each >= 1
    h: float                      #: voxel size, stage units, > 0
    lo: tuple[float, float, float]  #: world corner of the box (cell faces), stage units
    boundary: str = "fixed"       #: "fixed" (free-slip walls) or "periodic"

    def __post_init__(self) -> None:
        if len(self.shape) != 3 or min(self.shape) < 1:
            raise ValueError(f"fluid grid: shape must be three positive ints, got {self.shape}")
        if not (self.h > 0 and np.isfinite(self.h)):
            raise ValueError(f"fluid grid: voxel size must be > 0, got {self.h}")
        if self.boundary not in BOUNDARIES:
            raise ValueError(f"fluid grid: boundary {self.boundary!r} not in {BOUNDARIES}")

    @property
    def n(self) -> int:
        """Number of cells."""
        return int(np.prod(self.shape))

    @property
    def periodic(self) -> bool:
        return self.boundary == "periodic"

    @property
    def lo_array(self) -> np.ndarray:
        return np.asarray(self.lo, dtype=np.float64)

    @property
    def hi(self) -> np.ndarray:
        """World corner opposite ``lo``."""
        return self.lo_array + np.asarray(self.shape) * self.h

    @property
    def cell_centre_origin(self) -> np.ndarray:
        """World centre of cell (0, 0, 0): the ``origin`` of a :class:`usdfire.model.Grid`."""
        return self.lo_array + 0.5 * self.h

    def cell_centres(self) -> np.ndarray:
        """(nx, ny, nz, 3) world positions of the cell centres (numpy; for tests/glue)."""
        ax = [self.lo[a] + (np.arange(self.shape[a]) + 0.5) * self.h for a in range(3)]
        return np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1)

    def face_centres(self, c: int) -> np.ndarray:
        """(nx, ny, nz, 3) world positions of the stored faces of component ``c``."""
        ax = [self.lo[a] + (np.arange(self.shape[a]) + (0.0 if a == c else 0.5)) * self.h
              for a in range(3)]
        return np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1)

    def to_grid(self, data: np.ndarray, **metadata) -> Grid:
        """Wrap a cell-centred (nx, ny, nz[, 3]) array as a :class:`usdfire.model.Grid`."""
        return Grid(data=np.ascontiguousarray(data, dtype=np.float32), voxel_size=float(self.h),
                    origin=self.cell_centre_origin, grid_class="fog", metadata=dict(metadata))


@dataclass(frozen=True)
class GridSpec:
    """The fluid grid a ``FireSimulation`` asks for (``fire:fluid:resolution``,
    ``fire:fluid:boundary``, ``fire:fluid:domainMin/Max``), copied from the
    settings by :meth:`usdfire.fluid.params.FluidRunParams.from_settings`;
    :func:`grid_from_spec` checks it and turns it into a :class:`FluidGrid`."""

    where: str = "fluid"                  #: the simulation prim's path, named in errors
    resolution: object = (64, 64, 64)     #: three cell counts, each in [8, 1024]
    boundary: str = "fixed"               #: one of :data:`BOUNDARIES`
    domain_min: object = None             #: (3,) world corner, stage units; None = auto-fit
    domain_max: object = None             #: (3,) world corner, stage units; None = auto-fit


def _check_resolution(spec: GridSpec) -> tuple[int, int, int]:
    res = tuple(int(r) for r in np.asarray(spec.resolution).ravel())
    if len(res) != 3 or min(res) < 1:
        raise ValueError(f"{spec.where}: fire:fluid:resolution = {spec.resolution!r} "
                         f"must be three integers >= 1")
    return res  # type: ignore[return-value]


def grid_from_spec(spec: GridSpec, source_bounds: tuple[np.ndarray, np.ndarray] | None = None,
                   up: np.ndarray | None = None, headroom: float = 3.0,
                   margin: float = 0.5) -> FluidGrid:
    """The fluid grid for a ``FireSimulation``.

    * Domain given (``spec.domain_min/max``): the voxel size is the
      largest ``extent / resolution`` over the axes (voxels are cubes), the box
      starts at ``domain_min`` and covers at least the given box.
    * Otherwise auto-fit to ``source_bounds`` (world (min, max) of the fuels):
      the box is padded by ``margin`` × the source's largest extent on every
      side, and by ``headroom`` × that extent above it along ``up`` (smoke
      rises), then sized the same way.

    Raises ValueError naming ``spec.where`` and the attribute on bad input.
    """
    res = _check_resolution(spec)
    if spec.boundary not in BOUNDARIES:
        raise ValueError(f"{spec.where}: fire:fluid:boundary = {spec.boundary!r} "
                         f"must be one of {BOUNDARIES}")
    if spec.domain_min is not None and spec.domain_max is not None:
        lo = np.asarray(spec.domain_min, dtype=np.float64).reshape(3)
        hi = np.asarray(spec.domain_max, dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise ValueError(f"{spec.where}: fluid domain min {lo.tolist()} / max {hi.tolist()} "
                             f"must be finite with max > min on every axis")
    else:
        if source_bounds is None:
            raise ValueError(f"{spec.where}: no fluid domain given and no fuel bounds to fit it to")
        smin = np.asarray(source_bounds[0], dtype=np.float64).reshape(3)
        smax = np.asarray(source_bounds[1], dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(smin)) and np.all(np.isfinite(smax)) and np.all(smax >= smin)):
            raise ValueError(f"{spec.where}: fuel bounds {smin.tolist()}..{smax.tolist()} are invalid")
        size = float(np.max(smax - smin))
        if size <= 0:
            size = 1.0
        lo = smin - margin * size
        hi = smax + margin * size
        if up is not None:
            u = np.asarray(up, dtype=np.float64).reshape(3)
            u = u / max(np.linalg.norm(u), 1e-30)
            hi = hi + np.clip(u, 0, None) * headroom * size
            lo = lo + np.clip(u, None, 0) * headroom * size
    h = float(np.max((hi - lo) / np.asarray(res)))
    return FluidGrid(shape=res, h=h, lo=tuple(float(x) for x in lo), boundary=spec.boundary)
