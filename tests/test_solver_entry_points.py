"""Every solver has one entry-point shape, ``simulate(inputs, params, sink, ...)``,
with a frozen params dataclass of its package's ``params.py`` built from the
``FireSimulation`` settings; :mod:`usdfire.solver_params` range-checks inputs
built in Python through the same one check as the stage (usdfire.ranges)."""
from __future__ import annotations

import ast
import dataclasses
import inspect
from pathlib import Path

import numpy as np
import pytest

from usdfire import solver_params as P
from usdfire import tokens as T
from usdfire.fields.speed import SpreadParams
from usdfire.flames import pipeline as flames
from usdfire.flames.params import FlamesParams
from usdfire.fluid import pipeline as fluid
from usdfire.fluid.grid import GridSpec
from usdfire.fluid.params import FluidRunParams
from usdfire.model import Settings, SimInputs, StageInfo
from usdfire.surface import pipeline as surface
from usdfire.surface.params import SurfaceParams
from usdfire.voxel import pipeline as voxel
from usdfire.voxel.params import VoxelParams

ROOT = Path(__file__).resolve().parent.parent
SOLVERS = {surface: SurfaceParams, flames: FlamesParams, voxel: VoxelParams, fluid: FluidRunParams}


def _settings(**kw) -> Settings:
    return Settings(path="/World/Fire", start_time_code=1.0, end_time_code=24.0, time_codes_per_second=24.0,
                    **kw)


def _stage_info(meters_per_unit: float = 1.0, up_axis: str = "Y") -> StageInfo:
    return StageInfo(path="", default_prim="World", up_axis=up_axis, meters_per_unit=meters_per_unit,
                     time_codes_per_second=24.0, start_time_code=1.0, end_time_code=24.0)


def _inputs(**kw) -> SimInputs:
    return SimInputs(stage=_stage_info(0.01, "Z"), settings=_settings(**kw))


@pytest.mark.parametrize("module", list(SOLVERS), ids=lambda m: m.__name__)
def test_every_solver_takes_inputs_params_sink(module):
    params = list(inspect.signature(module.simulate).parameters.values())
    assert [p.name for p in params[:3]] == ["inputs", "params", "sink"]
    assert all(p.default is inspect.Parameter.empty for p in params[:3])   # no hidden default params
    assert module.simulate.__annotations__["params"] in (SOLVERS[module].__name__, SOLVERS[module])


@pytest.mark.parametrize("cls", list(SOLVERS.values()), ids=lambda c: c.__name__)
def test_params_are_frozen(cls):
    p = cls()
    field = dataclasses.fields(cls)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(p, field, getattr(p, field))


@pytest.mark.parametrize("module", list(SOLVERS), ids=lambda m: m.__name__)
def test_solver_reads_no_settings(module):
    """The solvers read their settings only through their params."""
    tree = ast.parse(Path(module.__file__).read_text())
    reads = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Attribute) and n.attr == "settings"]
    assert reads == [], f"{module.__name__} reads .settings at lines {reads}"


def test_builders_carry_the_settings_through_unchanged():
    s = _settings(seed=7, spread_speed=3.0, spread_wind_factor=0.5, spread_slope_factor=2.0,
                  flames_density=50.0, flames_segments=12, flames_lifetime=0.75,
                  flames_peak_length=20.0, flames_detach_rate=0.3, flames_buoyancy=40.0)
    spread = SpreadParams(speed=3.0, wind_factor=0.5, slope_factor=2.0)
    assert P.spread_params(s) == spread and P.surface_params(s) == SurfaceParams(spread=spread)
    assert P.flames_params(s) == FlamesParams(enabled=True, density=50.0, segments=12, lifetime=0.75,
                                              peak_length=20.0, detach_rate=0.3, buoyancy=40.0, seed=7,
                                              spread_speed=3.0)
    v = P.voxel_params(s, padding=3)
    assert (v.spread, v.seed, v.particle_lifetime, v.padding) == (spread, 7, 0.75, 3)
    inp = _inputs(fluid_viscosity=0.1, fluid_buoyancy=0.2, fluid_cooling=0.3,
                  fluid_ambient_temperature=280.0, fluid_enabled=True, fluid_resolution=(8, 9, 10),
                  fluid_boundary="periodic")
    run = P.fluid_params(inp, scheme="semi-lagrangian")
    f = run.physics
    assert (f.viscosity, f.buoyancy, f.cooling, f.ambient, f.scheme) == (0.1, 0.2, 0.3, 280.0,
                                                                         "semi-lagrangian")
    np.testing.assert_allclose(f.up, [0.0, 0.0, 1.0])
    assert run.enabled and run.grid == GridSpec(where="/World/Fire", resolution=(8, 9, 10), boundary="periodic",
                                                domain_min=None, domain_max=None)


def test_voxel_particle_lifetime_defaults_to_what_the_settings_default_gives():
    assert VoxelParams().particle_lifetime == Settings(path="/F", start_time_code=0, end_time_code=1,
                                                       time_codes_per_second=24).flames_lifetime
    assert P.voxel_params(_settings()).particle_lifetime == _settings().flames_lifetime


@pytest.mark.parametrize("build, attr, field, value", [
    (P.spread_params, T.SPREAD_SPEED, "spread_speed", -1.0),
    (P.spread_params, T.SPREAD_WIND_FACTOR, "spread_wind_factor", float("nan")),
    (P.spread_params, T.SPREAD_SLOPE_FACTOR, "spread_slope_factor", -0.1),
    (P.flames_params, T.FLAMES_SEGMENTS, "flames_segments", 65),
    (P.flames_params, T.FLAMES_LIFETIME, "flames_lifetime", 0.0),
    (P.flames_params, T.FLAMES_PEAK_LENGTH, "flames_peak_length", float("inf")),
    (P.flames_params, T.FLAMES_DENSITY, "flames_density", -5.0),
    (P.flames_params, T.FLAMES_DETACH_RATE, "flames_detach_rate", -0.5),
    (P.voxel_params, T.FLAMES_LIFETIME, "flames_lifetime", -1.0),
    (P.voxel_params, T.SPREAD_SPEED, "spread_speed", -1.0),
    (lambda s: P.fluid_params(SimInputs(stage=_stage_info(), settings=s)),
     T.FLUID_VISCOSITY, "fluid_viscosity", -1.0),
    (lambda s: P.fluid_params(SimInputs(stage=_stage_info(), settings=s)),
     T.FLUID_AMBIENT, "fluid_ambient_temperature", 0.0),
])
def test_builders_name_prim_attribute_and_value(build, attr, field, value):
    with pytest.raises(ValueError, match=rf"^/World/Fire: {attr} = {value!r} must be finite and "):
        build(_settings(**{field: value}))


def test_every_setting_is_checked_as_the_stage_checks_it():
    """The Python API refuses what ``check`` refuses, also for a solver that is off."""
    off = _settings(flames_enabled=False, flames_segments=0)
    with pytest.raises(ValueError, match=r"^/World/Fire: fire:flames:segments = 0 must be finite and in \[1, 64\]"):
        P.build(SimInputs(stage=_stage_info(), settings=off))
    assert FlamesParams.from_settings(off).enabled is False     # the builder itself assumes valid input


def test_build_checks_fuels_ignitions_and_winds_in_one_call():
    from usdfire.model import FuelMesh, WindBasis

    fuel = FuelMesh(path="/World/Plane", name="Plane", points=np.eye(3), faces=np.array([[0, 1, 2]]),
                    density=np.array([1.0, -1.0, 1.0]), oxygen=np.ones(3), burn_duration=0.0)
    wind = WindBasis(path="/World/Wind", type="turbulence", origin=np.zeros(3), direction=np.array([1.0, 0, 0]),
                     speed_times=np.zeros(1), speed_values=np.ones(1), radius=-1.0, frequency=1.0)
    inputs = SimInputs(stage=_stage_info(), settings=_settings(), fuels=[fuel], winds=[wind])
    with pytest.raises(ValueError) as exc:
        P.build(inputs)
    lines = str(exc.value).splitlines()
    assert lines == ["/World/Plane: primvars:fire:fuelDensity = -1.0 must be finite and >= 0 and <= 1000",
                     "/World/Plane: fire:fuel:burnDuration = 0.0 must be finite and > 0",
                     "/World/Wind: fire:wind:radius = -1.0 must be finite and >= 0"]


def test_spread_speed_is_range_checked_as_authored_in_metres_per_second():
    """In a centimetre stage the settings hold cm/s; the [0, 1000] m/s bound applies to m/s."""
    s = _settings(spread_speed=1500.0)                 # 15 m/s held as 1500 cm/s
    assert P.spread_params(s, meters_per_unit=0.01).speed == 1500.0
    assert P.voxel_params(s, meters_per_unit=0.01).spread.speed == 1500.0
    with pytest.raises(ValueError, match=r"fire:spread:speed = 1500.0 must be finite and in \[0, 1000\]"):
        P.spread_params(s)                               # a metre stage: 1500 m/s is absurd
