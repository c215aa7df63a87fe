"""Every solver's parameters from the ``FireSimulation`` settings, and the range check
for inputs built without a stage.

Each solver has one entry point of the same shape, ``simulate(inputs, params,
sink, ...)``, where ``params`` is the frozen dataclass of its package's
``params.py``, built by that dataclass's ``from_settings``:

* surface fronts: :class:`usdfire.surface.params.SurfaceParams`;
* flames: :class:`usdfire.flames.params.FlamesParams`;
* voxel fire: :class:`usdfire.voxel.params.VoxelParams`;
* stable fluids: :class:`usdfire.fluid.params.FluidRunParams`.

The builders and the solvers assume valid input. A stage's settings are checked
when it is read (the validation pass, :mod:`usdfire.stage.validate`); inputs
built in Python go through :func:`check`, which asks the same one check,
:func:`usdfire.ranges.violation`, for the same attributes in the same (schema)
units. :func:`build` is the Python API: one call that checks and returns every
solver's params (:class:`RunParams`); the per-solver functions below check the
settings that solver reads, then build. Errors are ValueErrors naming the prim,
the attribute and the value.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfire import ranges
from usdfire import tokens as T
from usdfire.fields.speed import SpreadParams
from usdfire.flames.params import FlamesParams
from usdfire.fluid.params import FluidRunParams
from usdfire.model import SimInputs, Settings
from usdfire.surface.params import SurfaceParams
from usdfire.voxel.params import VoxelParams


@dataclass(frozen=True)
class RunParams:
    """Every solver's params of one run (:func:`build`; the stage reader returns them too)."""

    surface: SurfaceParams
    flames: FlamesParams
    voxel: VoxelParams
    fluid: FluidRunParams


def setting_values(settings: Settings, meters_per_unit: float = 1.0) -> dict[str, object]:
    """The range-checked ``FireSimulation`` settings by attribute name, in the schema's units
    (the inverse of the reader's conversion; ``meters_per_unit``: the stage's)."""
    s, m = settings, float(meters_per_unit)
    return {
        T.SIM_START: s.start_time_code, T.SIM_END: s.end_time_code,
        T.SPREAD_SPEED: s.spread_speed * m, T.SPREAD_WIND_FACTOR: s.spread_wind_factor,
        T.SPREAD_SLOPE_FACTOR: s.spread_slope_factor,
        T.FLAMES_DENSITY: s.flames_density / (m * m), T.FLAMES_SEGMENTS: s.flames_segments,
        T.FLAMES_LIFETIME: s.flames_lifetime, T.FLAMES_PEAK_LENGTH: s.flames_peak_length * m,
        T.FLAMES_DETACH_RATE: s.flames_detach_rate, T.FLAMES_BUOYANCY: s.flames_buoyancy * m,
        T.FLUID_RESOLUTION: tuple(int(r) for r in np.asarray(s.fluid_resolution).ravel()),
        T.FLUID_VISCOSITY: s.fluid_viscosity * m * m, T.FLUID_BUOYANCY: s.fluid_buoyancy * m,
        T.FLUID_COOLING: s.fluid_cooling, T.FLUID_HEAT_RATE: s.fluid_heat_rate,
        T.FLUID_SMOKE_RATE: s.fluid_smoke_rate, T.FLUID_AMBIENT: s.fluid_ambient_temperature,
        T.LOOK_ISOVALUE: s.look.isovalue, T.LOOK_INTENSITY: s.look.intensity,
        T.LOOK_EXPOSURE: s.look.exposure,
    }


def _problems(where: str, values: dict[str, object]) -> list[str]:
    out = []
    for attr in ranges.check_order(values):
        value = values[attr]
        if isinstance(value, np.ndarray):          # per-vertex values: the first outside
            flat = value.ravel()
            bad = next((float(v) for v in flat if ranges.violation(attr, float(v))), None)
            if bad is not None:
                out.append(f"{where}: {attr} = {bad!r} {ranges.violation(attr, bad)}")
            continue
        broken = ranges.violation(attr, value)
        if broken:
            out.append(f"{where}: {attr} = {value!r} {broken}")
    return out


def _raise(problems: list[str]) -> None:
    if problems:
        raise ValueError("\n".join(problems))


def check_settings(settings: Settings, meters_per_unit: float = 1.0, names=None) -> None:
    """ValueError naming ``settings.path``, the attribute and the value for every setting
    (or every one of ``names``) outside its range."""
    values = setting_values(settings, meters_per_unit)
    if names is not None:
        values = {n: values[n] for n in names}
    _raise(_problems(settings.path, values))


def check(inputs: SimInputs) -> None:
    """The range check of :mod:`usdfire.ranges` on inputs built in Python: the settings,
    every fuel (per-vertex density and oxygen included), ignition and wind. ValueError
    listing each value outside its range, naming the prim and the attribute."""
    mpu = float(inputs.stage.meters_per_unit)
    found = _problems(inputs.settings.path, setting_values(inputs.settings, mpu))
    for f in inputs.fuels:
        # a mesh holds its primvar's values, or the attribute's where none is authored: both rows apply
        for attr, primvar, values in ((T.FUEL_DENSITY, T.PRIMVAR_FUEL_DENSITY, f.density),
                                      (T.FUEL_OXYGEN, T.PRIMVAR_OXYGEN, f.oxygen)):
            arr = np.asarray(values, dtype=np.float64)
            found += _problems(f.path, {primvar: arr}) or _problems(f.path, {attr: arr})
        found += _problems(f.path, {T.FUEL_BURN_DURATION: f.burn_duration})
    for v in inputs.volumes:
        found += _problems(v.path, {T.FUEL_DENSITY: v.fuel_density, T.FUEL_OXYGEN: v.oxygen,
                                    T.FUEL_BURN_DURATION: v.burn_duration,
                                    T.FUEL_ISOVALUE: v.isovalue})
    for ig in inputs.ignitions:
        found += _problems(ig.path, {T.IGNITION_TIME: ig.time})
    for w in inputs.winds:
        found += _problems(w.path, {T.WIND_RADIUS: w.radius, T.WIND_FREQUENCY: w.frequency / mpu,
                                    T.WIND_SPEED: np.asarray(w.speed_values, dtype=np.float64) * mpu})
    _raise(found)


def build(inputs: SimInputs, *, checked: bool = False, **voxel_tunables) -> RunParams:
    """Every solver's params of ``inputs``; :func:`check` first unless ``checked`` (the stage
    reader passes it: the validation pass has checked the same values)."""
    if not checked:
        check(inputs)
    s = inputs.settings
    return RunParams(surface=SurfaceParams.from_settings(s), flames=FlamesParams.from_settings(s),
                     voxel=VoxelParams.from_settings(s, **voxel_tunables),
                     fluid=FluidRunParams.from_settings(s, inputs.gravity))


_SPREAD = (T.SPREAD_SPEED, T.SPREAD_WIND_FACTOR, T.SPREAD_SLOPE_FACTOR)
_FLAMES = (T.FLAMES_DENSITY, T.FLAMES_SEGMENTS, T.FLAMES_LIFETIME, T.FLAMES_PEAK_LENGTH,
           T.FLAMES_DETACH_RATE, T.FLAMES_BUOYANCY)
_FLUID = (T.FLUID_RESOLUTION, T.FLUID_VISCOSITY, T.FLUID_BUOYANCY, T.FLUID_COOLING,
          T.FLUID_AMBIENT, T.FLUID_HEAT_RATE, T.FLUID_SMOKE_RATE)


def spread_params(settings: Settings, meters_per_unit: float = 1.0) -> SpreadParams:
    """``fire:spread:*``, checked (the speed as authored, in m/s: ``meters_per_unit`` is the stage's)."""
    check_settings(settings, meters_per_unit, _SPREAD)
    return SpreadParams.from_settings(settings)


def surface_params(settings: Settings, meters_per_unit: float = 1.0) -> SurfaceParams:
    """The surface fronts' params, ``fire:spread:*`` checked."""
    check_settings(settings, meters_per_unit, _SPREAD)
    return SurfaceParams.from_settings(settings)


def flames_params(settings: Settings) -> FlamesParams:
    """``fire:flames:*``, checked."""
    check_settings(settings, 1.0, _FLAMES)
    return FlamesParams.from_settings(settings)


def voxel_params(settings: Settings, meters_per_unit: float = 1.0, **tunables) -> VoxelParams:
    """The voxel fire's params: ``fire:spread:*``, ``fire:seed`` and the particle lifetime
    (``fire:flames:lifetime``), checked, plus ``tunables`` (the :class:`VoxelParams` fields
    not in the schema, e.g. ``padding=3``)."""
    check_settings(settings, meters_per_unit, _SPREAD + (T.FLAMES_LIFETIME,))
    return VoxelParams.from_settings(settings, **tunables)


def fluid_params(inputs: SimInputs, **overrides) -> FluidRunParams:
    """``fire:fluid:*``, checked: the physics (with the stage's gravity) and the grid spec;
    ``overrides``: other :class:`~usdfire.fluid.solver.FluidParams` fields (e.g.
    ``scheme="semi-lagrangian"``). The boundary and the domain are checked where the spec
    becomes a grid (:func:`usdfire.fluid.grid.grid_from_spec`)."""
    check_settings(inputs.settings, inputs.stage.meters_per_unit, _FLUID)
    return FluidRunParams.from_settings(inputs.settings, inputs.gravity, **overrides)
