"""Bad input: every case gives a message naming prim and attribute, exit code 1, nothing written."""
from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest
from pxr import Gf, Sdf, UsdGeom

from usd_helpers import make_grid_mesh, new_stage
from usdfire.cli import main
from usdfire.stage.author import add_ignition, add_simulation, add_wind, apply_fuel


def _scene(tmp_path, mutate):
    path = tmp_path / "bad.usda"
    stage = new_stage(path)
    mesh = make_grid_mesh(stage, "/World/Plane")
    apply_fuel(mesh.GetPrim())
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Plane", points=[(0.5, 0, 0.5)])
    add_simulation(stage, "/World/Fire")
    mutate(stage)
    stage.GetRootLayer().Save()
    return path


def _missing_target(stage):
    stage.GetPrimAtPath("/World/Fire/Ignite").GetRelationship("fire:target").SetTargets(["/World/Nope"])


def _only_noncombustible(stage):
    stage.GetPrimAtPath("/World/Plane").GetAttribute("fire:fuel:combustible").Set(False)


def _negative_density(stage):
    stage.GetPrimAtPath("/World/Plane").GetAttribute("fire:fuel:density").Set(-0.5)


def _negative_primvar(stage):
    apply_fuel(stage.GetPrimAtPath("/World/Plane"), vertex_density=[-1.0] + [1.0] * 24)


def _nan_points(stage):
    attr = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Plane")).GetPointsAttr()
    pts = list(attr.Get()); pts[3] = Gf.Vec3f(float("nan"), 0, 0); attr.Set(pts)


def _degenerate(stage):
    attr = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Plane")).GetPointsAttr()
    attr.Set([Gf.Vec3f(0, 0, 0)] * len(attr.Get()))


def _bad_index(stage):
    attr = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Plane")).GetFaceVertexIndicesAttr()
    idx = list(attr.Get()); idx[0] = 999; attr.Set(idx)


def _bad_wind(stage):
    add_wind(stage, "/World/Fire/Wind", type="uniform", direction=(0, 0, 0))


def _bad_thresholds(stage):
    stage.GetPrimAtPath("/World/Fire").GetAttribute("fire:look:layerThresholds").Set([0.5, 1.0, 2.0])


def _end_before_start(stage):
    p = stage.GetPrimAtPath("/World/Fire")
    p.GetAttribute("fire:startTime").Set(10.0); p.GetAttribute("fire:endTime").Set(2.0)


CASES = [
    (_missing_target, "/World/Fire/Ignite.fire:target", "does not exist"),
    (_only_noncombustible, "/World/Plane.fire:fuel:combustible", "nothing can burn"),
    (_negative_density, "/World/Plane.fire:fuel:density", "-0.5"),
    (_negative_primvar, "/World/Plane.primvars:fire:fuelDensity", "value -1.0 at index 0 must be finite and >= 0"),
    (_nan_points, "/World/Plane.points", "non-finite point (NaN/inf) at index 3"),
    (_degenerate, "/World/Plane.points", "degenerate mesh"),
    (_bad_index, "/World/Plane.faceVertexIndices", "out of range"),
    (_bad_wind, "/World/Fire/Wind.fire:wind:direction", "non-zero"),
    (_bad_thresholds, "/World/Fire.fire:look:layerThresholds", "strictly decreasing"),
    (_end_before_start, "/World/Fire.fire:endTime", "before start time"),
]


@pytest.mark.parametrize("mutate,where,text", CASES, ids=[c[0].__name__.strip("_") for c in CASES])
def test_bad_input_reported_and_nothing_written(tmp_path, capsys, mutate, where, text):
    path = _scene(tmp_path, mutate)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    line = next((l for l in out.splitlines() if where in l), None)
    assert line is not None and text in line, out
    assert main(["simulate", str(path), "-o", str(tmp_path / "fire.usda")]) == 1
    err = capsys.readouterr().err
    assert where in err and "nothing written" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.usda"]
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest


def test_missing_file_and_unopenable_stage(tmp_path, capsys):
    assert main(["check", str(tmp_path / "nope.usda")]) == 1
    assert "stage file not found" in capsys.readouterr().err
    junk = tmp_path / "junk.usda"
    junk.write_text("#usda 1.0\n def Xform \"A\" {{{ \n")
    assert main(["info", str(junk)]) == 1
    assert "cannot open stage" in capsys.readouterr().err


def test_clean_stage_checks_ok_and_info_describes(fire_stage, capsys):
    assert main(["check", str(fire_stage)]) == 0
    assert "0 error(s)" in capsys.readouterr().out
    assert main(["info", str(fire_stage)]) == 0
    out = capsys.readouterr().out
    assert "surface fuel /World/Plane: 25 vertices, 32 triangles" in out
    assert "ignition /World/Fire/Ignite -> /World/Plane: 1 seed(s)" in out


def test_console_script_exit_code(tmp_path):
    path = _scene(tmp_path, _negative_density)
    exe = [sys.executable, "-m", "usdfire.cli", "check", str(path)]
    proc = subprocess.run(exe, capture_output=True, text=True)
    assert proc.returncode == 1 and "fire:fuel:density" in proc.stdout
