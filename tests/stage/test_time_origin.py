"""Time origin: the same shot numbered from 1 and from 1001 gives the same fire.

Every time-dependent input (ignition time, wind speed samples, turbulence,
the voxel and fluid solvers' clocks) is read as seconds since the
simulation's start, so shifting every time code by 1000 shifts the output's
time codes by 1000 and nothing else (usdfire.model.FrameClock).
"""
from __future__ import annotations

import usdfire  # noqa: F401

import numpy as np
import trimesh
from pxr import Usd, UsdGeom

from usd_helpers import add_trimesh, new_stage
from usdfire.cli import main
from usdfire.stage.author import add_ignition, add_simulation, add_wind, apply_fuel

N_FRAMES = 10


def _shot(path, first: int):
    """A sphere with a gusting breeze and turbulence, the shot's frames first..first+9."""
    stage = new_stage(path)
    stage.SetStartTimeCode(first)
    stage.SetEndTimeCode(first + N_FRAMES - 1)
    tm = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    mesh = add_trimesh(stage, "/World/Ball", tm, translate=(0, 0.3, 0))
    apply_fuel(mesh.GetPrim(), burn_duration=2.0)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Ball", points=[(0.3, 0.3, 0)],
                 time=first + 1)
    add_wind(stage, "/World/Fire/Gust", type="uniform", direction=(1, 0, 0),
             speed={first: 0.1, first + 6: 0.5})
    add_wind(stage, "/World/Fire/Eddies", type="turbulence", speed=0.4)
    add_simulation(stage, "/World/Fire", spread_speed=0.3, start_time=first,
                   end_time=first + N_FRAMES - 1, seed=5, flames_density=1500)
    stage.GetRootLayer().Save()
    return path


def test_shot_from_1001_gives_the_same_flames_as_from_1(tmp_path):
    outs = {}
    for first in (1, 1001):
        scene = _shot(tmp_path / f"shot{first}.usda", first)
        out = tmp_path / f"fire{first}.usda"
        assert main(["simulate", str(scene), "-o", str(out), "-q"]) == 0
        outs[first] = Usd.Stage.Open(str(out))
    a, b = outs[1], outs[1001]
    fl_a = UsdGeom.BasisCurves(a.GetPrimAtPath("/World/Fire/Flames"))
    fl_b = UsdGeom.BasisCurves(b.GetPrimAtPath("/World/Fire/Flames"))
    fr_a = UsdGeom.BasisCurves(a.GetPrimAtPath("/World/Fire/Fronts/World__Ball"))
    fr_b = UsdGeom.BasisCurves(b.GetPrimAtPath("/World/Fire/Fronts/World__Ball"))
    n_flames = 0
    for k in range(N_FRAMES):
        pa = np.asarray(fl_a.GetPointsAttr().Get(1 + k))
        pb = np.asarray(fl_b.GetPointsAttr().Get(1001 + k))
        assert np.array_equal(pa, pb), f"flames differ at frame {k} of the shot"
        n_flames += len(pa)
        assert np.array_equal(np.asarray(fr_a.GetPointsAttr().Get(1 + k)),
                              np.asarray(fr_b.GetPointsAttr().Get(1001 + k)))
    assert n_flames > 0                       # the comparison saw flames, not two empty shots
    it_a = np.asarray(UsdGeom.PrimvarsAPI(a.GetPrimAtPath("/World/Ball")).GetPrimvar("fire:ignitionTime").Get())
    it_b = np.asarray(UsdGeom.PrimvarsAPI(b.GetPrimAtPath("/World/Ball")).GetPrimvar("fire:ignitionTime").Get())
    reached = np.isfinite(it_a)
    assert reached.any() and np.array_equal(reached, np.isfinite(it_b))
    assert np.allclose(it_b[reached] - it_a[reached], 1000.0, atol=1e-3)
