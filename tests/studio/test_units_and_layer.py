"""Units/axes of a fire layer (usdfire.stage.units) and new_fire_layer (usdfire.stage.author)."""
from __future__ import annotations

import pytest
from pxr import Sdf, Usd, UsdGeom

import usdfire  # noqa: F401
from usdfire.cli import main
from usdfire.stage.author import add_ignition, add_simulation, apply_fuel, new_fire_layer
from usdfire.stage.units import units_problems

from usd_helpers import make_grid_mesh


def _metre_asset(path):
    st = Usd.Stage.CreateNew(str(path))
    make_grid_mesh(st, "/World/Plane", n=4)
    st.SetDefaultPrim(st.GetPrimAtPath("/World"))
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y)
    st.SetTimeCodesPerSecond(30)
    st.SetFramesPerSecond(30)
    st.SetStartTimeCode(5)
    st.SetEndTimeCode(20)
    st.GetRootLayer().Save()
    return path


def test_bare_sublayer_over_a_metre_asset_is_an_error_naming_both_values(tmp_path, capsys):
    asset = _metre_asset(tmp_path / "asset.usda")
    layer = Sdf.Layer.CreateNew(str(tmp_path / "scene.usda"))   # the README's old pattern
    layer.subLayerPaths.append("./asset.usda")
    stage = Usd.Stage.Open(layer)
    apply_fuel(stage.GetPrimAtPath("/World/Plane"), density=1.0)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Plane", points=[(0.5, 0, 0.5)])
    add_simulation(stage, "/World/Fire", spread_speed=0.1)
    layer.Save()
    assert main(["check", str(tmp_path / "scene.usda")]) == 1
    out = capsys.readouterr().out
    assert (f"error: {tmp_path / 'scene.usda'}.metersPerUnit: the root layer authors no metersPerUnit, "
            f"so USD uses its fallback 0.01, but {asset} under it authors metersPerUnit = 1. "
            "Fix: add metersPerUnit = 1 to the root layer's metadata") in out
    # upAxis Y is USD's fallback and what the asset authors: the stage is right as it is
    assert ".upAxis: the root layer authors no upAxis" not in out
    assert main(["simulate", str(tmp_path / "scene.usda"), "-o", str(tmp_path / "fire.usda"), "-q"]) == 1
    assert not (tmp_path / "fire.usda").exists()


def test_new_fire_layer_copies_the_asset_metadata(tmp_path):
    _metre_asset(tmp_path / "assets" / "asset.usda")
    stage = new_fire_layer(tmp_path / "shots" / "scene.usda", over=tmp_path / "assets" / "asset.usda")
    root = stage.GetRootLayer()
    assert list(root.subLayerPaths) == ["../assets/asset.usda"]
    assert root.pseudoRoot.GetInfo("metersPerUnit") == 1.0
    assert root.pseudoRoot.GetInfo("upAxis") == "Y"
    assert root.timeCodesPerSecond == 30 and root.framesPerSecond == 30
    assert (root.startTimeCode, root.endTimeCode) == (5, 20)
    assert root.defaultPrim == "World"
    assert stage.GetEditTarget().GetLayer() == root
    assert units_problems(stage) == []
    with pytest.raises(ValueError, match="already exists"):
        new_fire_layer(tmp_path / "shots" / "scene.usda", over=tmp_path / "assets" / "asset.usda")
    with pytest.raises(ValueError, match="cannot open the asset"):
        new_fire_layer(tmp_path / "other.usda", over=tmp_path / "missing.usda")


def test_new_fire_layer_can_reference_the_default_prim(tmp_path):
    _metre_asset(tmp_path / "asset.usda")
    stage = new_fire_layer(tmp_path / "scene.usda", over=tmp_path / "asset.usda", reference=True)
    assert stage.GetPrimAtPath("/World/Plane").IsA(UsdGeom.Mesh)
    assert units_problems(stage) == []


def test_a_referenced_layer_in_other_units_is_a_warning(tmp_path):
    _metre_asset(tmp_path / "asset.usda")
    st = Usd.Stage.CreateNew(str(tmp_path / "shot.usda"))
    UsdGeom.SetStageMetersPerUnit(st, 0.01)
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y)
    st.DefinePrim("/Shot").GetReferences().AddReference("./asset.usda")
    problems = units_problems(st)
    assert [(p.attribute, p.severity) for p in problems] == [("metersPerUnit", "warning")]
    assert "does not rescale" in problems[0].message
