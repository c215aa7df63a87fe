"""A checking pass-through :class:`usdfire.model.OutputSink`: non-finite values never reach a layer.

Every array a solver hands to the sink (curve and point positions, widths,
primvars, grids, mesh points) is checked before it is passed on; the first
NaN or infinity stops the run with :class:`NonFiniteOutput`, naming the solver,
the output prim, what held it and the frame. The one exception is the
documented sentinel: ``primvars:fire:ignitionTime`` holds +inf for vertices the
front never reached (NaN and -inf are still refused there).
"""
from __future__ import annotations

import numpy as np

from usdfire import tokens as T


class NonFiniteOutput(ValueError):
    """A solver produced NaN or infinity; nothing of the run is written."""


def _bad(values, allow_pos_inf: bool = False) -> int | None:
    """Index of the first non-finite entry of ``values`` (flattened), or None."""
    a = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(a) | (np.isposinf(a) if allow_pos_inf else False)
    if ok.all():
        return None
    return int(np.flatnonzero(~ok.ravel())[0])


class FiniteSink:
    """Wraps ``sink``; raises :class:`NonFiniteOutput` instead of passing on NaN/inf."""

    def __init__(self, sink, solver: str):
        self._sink = sink
        self.solver = solver

    def _check(self, path, time, what, values, allow_pos_inf=False):
        if values is None:
            return
        i = _bad(values, allow_pos_inf)
        if i is not None:
            v = np.asarray(values, dtype=np.float64).ravel()[i]
            frame = "(not time-sampled)" if time is None else f"at frame {float(time):g}"
            raise NonFiniteOutput(f"solver {self.solver!r} produced a non-finite value ({v}) in {what} of "
                                  f"{path} {frame}; nothing written. The input is in range but the solver "
                                  "diverged: try a smaller time step (higher timeCodesPerSecond), a "
                                  "coarser or finer grid, or milder parameters")

    def curves(self, path, time, points, counts, *, wrap="nonperiodic", widths=None,
               uniform_primvars=None):
        self._check(path, time, "points", points)
        self._check(path, time, "widths", widths)
        for name, v in (uniform_primvars or {}).items():
            self._check(path, time, f"primvar {name}", v)
        self._sink.curves(path, time, points, counts, wrap=wrap, widths=widths,
                          uniform_primvars=uniform_primvars)

    def points(self, path, time, points, *, widths=None, primvars=None, ids=None, velocities=None):
        self._check(path, time, "points", points)
        self._check(path, time, "widths", widths)
        self._check(path, time, "velocities", velocities)
        for name, v in (primvars or {}).items():
            self._check(path, time, f"primvar {name}", v)
        self._sink.points(path, time, points, widths=widths, primvars=primvars, ids=ids,
                          velocities=velocities)

    def vertex_primvar(self, mesh_path, name, values, time=None):
        sentinel = name in (T.PRIMVAR_IGNITION_TIME, T.PRIMVAR_IGNITION_TIME.removeprefix("primvars:"))
        self._check(mesh_path, time, f"primvar {name}", values, allow_pos_inf=sentinel)
        self._sink.vertex_primvar(mesh_path, name, values, time)

    def arrival_lattice(self, mesh_path, level, values):
        self._check(mesh_path, None, T.PRIMVAR_IGNITION_LATTICE, values, allow_pos_inf=True)
        self._sink.arrival_lattice(mesh_path, level, values)

    def volume(self, path, time, grids):
        for name, g in grids.items():
            self._check(path, time, f"grid {name!r}", g.data)
            self._check(path, time, f"grid {name!r} origin", g.origin)
            self._check(path, time, f"grid {name!r} voxel size", [g.voxel_size])
        self._sink.volume(path, time, grids)

    def mesh(self, path, time, points, faces):
        self._check(path, time, "points", points)
        self._sink.mesh(path, time, points, faces)
