"""Run the smoke/heat solver over a simulation's frame range and write one Volume per frame.

``simulate(inputs, params, sink, emitters)`` is what :mod:`usdfire.sim` calls when
``fire:fluid:enabled`` is true. ``emitters(t_seconds)`` returns what the fire
injects at that instant — ``(positions (N,3) world, heat (N,) K·unit³/s,
smoke (N,) density·unit³/s, velocity (N,3) unit/s)`` — and is called at the
start of every sub-step. Per frame of ``inputs.clock`` the sink receives
``sink.volume("Smoke", time_code, {"density", "temperature", "vel"})``,
cell-centred :class:`usdfire.model.Grid` s whose ``origin`` is the centre of
voxel (0,0,0), so the volume sits where the fire is.

Sub-stepping: the scheme is stable for any dt, but accuracy wants the gas to
cross at most ``cfl`` cells per sub-step, so each frame is split into
``clamp(ceil(max|u| · dt_frame / (cfl · h)), 1, max_substeps)`` equal steps.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from usdfire.fluid.grid import FluidGrid, grid_from_spec
from usdfire.fluid.params import FluidRunParams
from usdfire.fluid.solver import FluidSolver
from usdfire.fluid.sources import Emitters
from usdfire.model import OutputSink, SimInputs

EmitterFn = Callable[[float], tuple]

#: output prim path (relative to the simulation prim), per docs/outputs.md
SMOKE_PATH = "Smoke"


@dataclass
class FluidResult:
    """What the fluid run produced (the grids themselves went to the sink)."""

    grid: FluidGrid
    time_codes: list[float] = field(default_factory=list)
    frame_stats: list[dict] = field(default_factory=list)  #: per frame: substeps, pressure iterations/residual, max speed, totals
    density: np.ndarray | None = None        #: final (nx, ny, nz) smoke density
    temperature: np.ndarray | None = None    #: final (nx, ny, nz) K
    velocity: np.ndarray | None = None       #: final (nx, ny, nz, 3) stage units / s


def fuel_bounds(inputs: SimInputs) -> tuple[np.ndarray, np.ndarray] | None:
    """World (min, max) over every surface and volume fuel, or None when there are none;
    a moving fuel counts with every pose of the run (the domain stays fixed in the world)."""
    pts = [f.points for f in inputs.fuels if f.points.size]
    pts += [np.asarray(f.motion.bounds()) for f in inputs.fuels if f.motion is not None]
    for v in inputs.volumes:
        n = np.asarray(v.density.shape)
        corners = np.array([[i, j, k, 1.0] for i in (-0.5, n[0] - 0.5) for j in (-0.5, n[1] - 0.5)
                            for k in (-0.5, n[2] - 0.5)])
        pts.append((corners @ v.index_to_world.T)[:, :3])
        if v.motion is not None:        # every rigid pose of the run
            posed = np.einsum("sij,nj->sni", v.motion.matrices, corners @ v.index_to_world.T)
            pts.append(posed[..., :3].reshape(-1, 3))
    if not pts:
        return None
    allp = np.concatenate(pts, axis=0)
    return allp.min(axis=0), allp.max(axis=0)


def frame_grids(solver: FluidSolver) -> dict:
    """The three output grids of the current state (numpy copies)."""
    g, amb = solver.grid, solver.params.ambient
    return {
        "density": g.to_grid(solver.density_array(), units="smoke density"),
        "temperature": g.to_grid(solver.temperature_array(), units="K", background=amb),
        "vel": g.to_grid(solver.cell_velocity(), units="stage units / s"),
    }


def simulate(inputs: SimInputs, params: FluidRunParams, sink: OutputSink, emitters: EmitterFn, *,
             grid: FluidGrid | None = None,
             cfl: float = 2.0, max_substeps: int = 8, path: str = SMOKE_PATH) -> FluidResult | None:
    """Simulate smoke and heat over ``inputs.clock``; None when ``fire:fluid:enabled`` is false.

    ``params``: :meth:`usdfire.fluid.params.FluidRunParams.from_settings` (the checked
    ``fire:fluid:*`` settings). The grid comes from ``params.grid``
    (:func:`usdfire.fluid.grid.grid_from_spec`) unless ``grid`` is given.
    """
    if not params.enabled:
        return None
    if not (cfl > 0 and max_substeps >= 1):
        raise ValueError(f"{params.grid.where}: fluid cfl {cfl} must be > 0 and max_substeps "
                         f"{max_substeps} >= 1")
    grid = grid or grid_from_spec(params.grid, fuel_bounds(inputs), up=params.physics.up)
    solver = FluidSolver(grid, params.physics)
    clock = inputs.clock
    secs = clock.seconds
    result = FluidResult(grid=grid)
    solver.time = float(secs[0])
    for f, code in enumerate(clock.codes):
        stats = {"substeps": 0, "pressure_iterations": 0, "pressure_residual": 0.0}
        if f > 0:
            t0, t1 = float(secs[f - 1]), float(secs[f])
            dt_frame = t1 - t0
            n_sub = int(np.clip(np.ceil(solver.max_speed() * dt_frame / (cfl * grid.h)), 1, max_substeps))
            dt = dt_frame / n_sub
            for k in range(n_sub):
                t = t0 + k * dt
                e = Emitters.from_tuple(emitters(t))
                st = solver.step(dt, e)
                stats["pressure_iterations"] += st.pressure_iterations
                stats["pressure_residual"] = max(stats["pressure_residual"], st.pressure_residual)
            stats["substeps"] = n_sub
            solver.time = t1
        grids = frame_grids(solver)
        stats["max_speed"] = float(np.abs(grids["vel"].data).max())
        stats["smoke_total"] = float(grids["density"].data.sum() * grid.h ** 3)
        stats["max_temperature"] = float(grids["temperature"].data.max())
        sink.volume(path, float(code), grids)
        result.time_codes.append(float(code))
        result.frame_stats.append(stats)
    result.density = solver.density_array()
    result.temperature = solver.temperature_array()
    result.velocity = solver.cell_velocity()
    return result
