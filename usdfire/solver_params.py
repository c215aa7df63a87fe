"""Every solver's parameters, built from the ``FireSimulation`` settings and checked once.

Each solver has one entry point of the same shape, ``simulate(inputs, params,
sink, ...)``, where ``params`` is a frozen dataclass of its own package (or of
the shared floor, :mod:`usdfire.fields`):

* surface fronts: :func:`usdfire.surface.pipeline.simulate` takes
  :class:`~usdfire.fields.speed.SpreadParams` (:func:`spread_params`);
* flames: :func:`usdfire.flames.pipeline.simulate` takes
  :class:`~usdfire.flames.params.FlamesParams` (:func:`flames_params`);
* voxel fire: :func:`usdfire.voxel.pipeline.simulate` takes
  :class:`~usdfire.voxel.pipeline.VoxelParams` (:func:`voxel_params`);
* stable fluids: :func:`usdfire.fluid.pipeline.simulate` takes
  :class:`~usdfire.fluid.pipeline.FluidRunParams` (:func:`fluid_params`): the
  solver's :class:`~usdfire.fluid.solver.FluidParams` and the grid's
  :class:`~usdfire.fluid.grid.GridSpec`.

This module is the one place that turns :class:`usdfire.model.Settings` into
those dataclasses, and the one place the solvers' settings are range-checked
(against :data:`usdfire.ranges.RANGES`, the table the stage validation pass
uses too); the solvers take their params as given. Errors are ValueErrors
naming the simulation prim, the attribute and the value. :mod:`usdfire.sim`
builds each solver's params just before running it, so a disabled solver's
settings are not checked here (the stage validation pass checks them all).
Units are those of ``Settings``: stage units and seconds, already converted.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from usdfire import tokens as T
from usdfire.fields.speed import SpreadParams
from usdfire.flames.params import FlamesParams
from usdfire.fluid.grid import GridSpec
from usdfire.fluid.pipeline import FluidRunParams
from usdfire.fluid.solver import FluidParams
from usdfire.model import SimInputs, Settings
from usdfire.ranges import RANGES
from usdfire.voxel.pipeline import VoxelParams


def check_ranges(settings: Settings, values: dict[str, object]) -> None:
    """ValueError naming ``settings.path``, the attribute and the value for the
    first of ``values`` ({attribute name: value}) outside its range."""
    for attr, value in values.items():
        r = RANGES[attr]
        if not r.contains(int(value) if attr == T.FLAMES_SEGMENTS else value):
            raise ValueError(f"{settings.path}: {attr} = {value!r} must be finite and {r.rule}")


def spread_params(settings: Settings, meters_per_unit: float = 1.0) -> SpreadParams:
    """``fire:spread:*`` for the surface and voxel fronts. The speed is held in stage
    units/s and checked as authored, in m/s (``meters_per_unit``: the stage's)."""
    s = settings
    check_ranges(s, {T.SPREAD_SPEED: s.spread_speed * meters_per_unit,
                     T.SPREAD_WIND_FACTOR: s.spread_wind_factor,
                     T.SPREAD_SLOPE_FACTOR: s.spread_slope_factor})
    return SpreadParams(speed=float(s.spread_speed), wind_factor=float(s.spread_wind_factor),
                        slope_factor=float(s.spread_slope_factor))


def flames_params(settings: Settings) -> FlamesParams:
    """``fire:flames:*`` (checked only when the flames are enabled, as they only then run)."""
    s = settings
    if s.flames_enabled:
        check_ranges(s, {T.FLAMES_DENSITY: s.flames_density, T.FLAMES_SEGMENTS: s.flames_segments,
                         T.FLAMES_LIFETIME: s.flames_lifetime,
                         T.FLAMES_PEAK_LENGTH: s.flames_peak_length,
                         T.FLAMES_DETACH_RATE: s.flames_detach_rate})
    return FlamesParams(enabled=bool(s.flames_enabled), density=s.flames_density,
                        segments=int(s.flames_segments), lifetime=s.flames_lifetime,
                        peak_length=s.flames_peak_length, detach_rate=s.flames_detach_rate,
                        buoyancy=s.flames_buoyancy, seed=s.seed, spread_speed=s.spread_speed)


def voxel_params(settings: Settings, meters_per_unit: float = 1.0, **tunables) -> VoxelParams:
    """The voxel fire's params: ``fire:spread:*``, ``fire:seed`` and the particle
    lifetime (``fire:flames:lifetime``, > 0), plus ``tunables`` (the
    :class:`VoxelParams` fields not in the schema, e.g. ``padding=3``)."""
    s = settings
    check_ranges(s, {T.FLAMES_LIFETIME: s.flames_lifetime})
    return VoxelParams(spread=spread_params(s, meters_per_unit), seed=int(s.seed),
                       particle_lifetime=float(s.flames_lifetime), **tunables)


def fluid_params(inputs: SimInputs, **overrides) -> FluidRunParams:
    """``fire:fluid:*``: the physics (with the stage's gravity) and the grid spec;
    ``overrides``: other :class:`FluidParams` fields (e.g. ``scheme="semi-lagrangian"``).
    The grid spec is checked where it becomes a grid (:func:`usdfire.fluid.grid.grid_from_spec`)."""
    s = inputs.settings
    check_ranges(s, {T.FLUID_VISCOSITY: s.fluid_viscosity, T.FLUID_BUOYANCY: s.fluid_buoyancy,
                     T.FLUID_COOLING: s.fluid_cooling, T.FLUID_AMBIENT: s.fluid_ambient_temperature})
    p = FluidParams(viscosity=float(s.fluid_viscosity), buoyancy=float(s.fluid_buoyancy),
                    cooling=float(s.fluid_cooling), ambient=float(s.fluid_ambient_temperature),
                    gravity=tuple(np.asarray(inputs.gravity, dtype=float)))
    p = replace(p, **overrides)
    p.validate(s.path)
    grid = GridSpec(where=s.path, resolution=s.fluid_resolution, boundary=s.fluid_boundary,
                    domain_min=s.fluid_domain_min, domain_max=s.fluid_domain_max)
    return FluidRunParams(physics=p, grid=grid, enabled=bool(s.fluid_enabled))
