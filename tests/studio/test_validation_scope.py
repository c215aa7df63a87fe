"""Scope of UsdValidation findings in ``check`` (usdfire.stage.validate)."""
from __future__ import annotations

from pxr import Sdf, Usd, UsdGeom

import usdfire  # noqa: F401
from usdfire.stage.author import add_ignition, add_simulation, apply_fuel
from usdfire.stage.problems import errors
from usdfire.stage.validate import check
from usdfire.stage.validate_usd import LISTED_FINDINGS

from usd_helpers import make_grid_mesh, new_stage


def _stage(tmp_path, n_clutter=8):
    stage = new_stage(tmp_path / "scene.usda")
    apply_fuel(make_grid_mesh(stage, "/World/Plane").GetPrim(), density=1.0)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Plane", points=[(0.5, 0, 0.5)])
    add_simulation(stage, "/World/Fire", spread_speed=0.1)
    for i in range(n_clutter):          # nested gprims elsewhere: invalid, but not about fire
        UsdGeom.Mesh.Define(stage, f"/World/Prop{i}")
        UsdGeom.Mesh.Define(stage, f"/World/Prop{i}/Inner")
    return stage


def test_findings_elsewhere_are_counted_warnings(tmp_path):
    problems = check(_stage(tmp_path))
    assert errors(problems) == []
    listed = [p for p in problems if "[InvalidNestedGprims]" in p.message]
    assert len(listed) == LISTED_FINDINGS and all(p.severity == "warning" for p in listed)
    summary = [p for p in problems if "outside the fire setup" in p.message]
    assert len(summary) == 1 and summary[0].message.startswith("8 UsdValidation finding(s)")


def test_strict_lists_every_finding_as_an_error(tmp_path):
    problems = errors(check(_stage(tmp_path), strict=True))
    assert len([p for p in problems if "[InvalidNestedGprims]" in p.message]) == 8


def test_a_geometry_finding_on_a_fuel_is_an_error(tmp_path):
    stage = _stage(tmp_path, n_clutter=0)
    UsdGeom.Mesh.Define(stage, "/World/Plane/Inner")      # below the fuel: takes part in the fire
    errs = errors(check(stage))
    assert [(p.path, "[InvalidNestedGprims]" in p.message) for p in errs] == [("/World/Plane/Inner", True)]


def test_missing_file_format_is_named(tmp_path):
    stage = _stage(tmp_path, n_clutter=0)
    (tmp_path / "cache.abc").write_text("not usd")
    stage.GetRootLayer().subLayerPaths.append("./cache.abc")
    # a sublayer is checked before UsdValidation runs (usdfire.stage.validate._check_layers)
    msgs = [p.message for p in check(stage) if "cache.abc" in p.message]
    assert msgs and "no file format plug-in for .abc files" in msgs[0]
