"""The output-path guard through ``usdfire simulate``: refused outputs exit 1, say
"nothing written", and leave every input file byte-identical."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

import usdfire  # noqa: F401
from usdfire.cli import main
from usdfire.model import Grid
from usdfire.stage.author import add_ignition, add_simulation, add_wind, apply_fuel, new_fire_layer
from usdfire.stage.vdb import write_vdb

from usd_helpers import make_grid_mesh


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture
def project(tmp_path):
    """asset.usda (references part.usda), scene.usda (fire layer sublayering asset.usda),
    with a field wind read from wind/breeze.vdb. Returns the folder."""
    part = Usd.Stage.CreateNew(str(tmp_path / "part.usda"))
    make_grid_mesh(part, "/Part/Render", n=6)
    part.SetDefaultPrim(part.GetPrimAtPath("/Part"))
    UsdGeom.SetStageUpAxis(part, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(part, 1.0)
    part.GetRootLayer().Save()
    asset = Usd.Stage.CreateNew(str(tmp_path / "asset.usda"))
    UsdGeom.Xform.Define(asset, "/World")
    asset.SetDefaultPrim(asset.GetPrimAtPath("/World"))
    asset.DefinePrim("/World/Part").GetReferences().AddReference("./part.usda")
    UsdGeom.SetStageUpAxis(asset, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(asset, 1.0)
    asset.SetStartTimeCode(1)
    asset.SetEndTimeCode(4)
    asset.GetRootLayer().Save()
    (tmp_path / "wind").mkdir()
    vel = np.zeros((4, 4, 4, 3), np.float32)
    vel[..., 0] = 0.5
    write_vdb(tmp_path / "wind" / "breeze.vdb", {"vel": Grid(data=vel, voxel_size=0.2, origin=np.zeros(3))})
    stage = new_fire_layer(tmp_path / "scene.usda", over=tmp_path / "asset.usda")
    apply_fuel(stage.GetPrimAtPath("/World/Part/Render"), density=1.0)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Part/Render", points=[(0.5, 0, 0.5)])
    add_wind(stage, "/World/Fire/Breeze", type="field", file="./wind/breeze.vdb", field_name="vel")
    add_simulation(stage, "/World/Fire", spread_speed=0.1, flames_enabled=False)
    stage.GetRootLayer().Save()
    return tmp_path


def _refused(project: Path, output: str, capsys, expect: str) -> None:
    before = _snapshot(project)
    code = main(["simulate", str(project / "scene.usda"), "-o", output, "-q"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "nothing written" in err and expect in err, err
    assert "Traceback" not in err
    assert _snapshot(project) == before


def test_a_sound_output_is_written(project, capsys):
    assert main(["simulate", str(project / "scene.usda"), "-o", str(project / "out" / "fire.usda"), "-q"]) == 0
    assert (project / "out" / "fire.usda").is_file()


def test_refuses_the_root_layer(project, capsys):
    _refused(project, str(project / "scene.usda"), capsys, "the input's root layer")


def test_refuses_a_sublayer(project, capsys):
    _refused(project, str(project / "asset.usda"), capsys, "a layer of the input's layer stack")


def test_refuses_a_sublayer_through_a_symlink(project, capsys):
    (project / "link.usda").symlink_to(project / "asset.usda")
    _refused(project, str(project / "link.usda"), capsys, "a layer of the input's layer stack")


def test_refuses_a_referenced_layer(project, capsys):
    _refused(project, str(project / "part.usda"), capsys, "a layer the input references or payloads")


def test_refuses_a_payloaded_layer(project, capsys):
    layer = Sdf.Layer.FindOrOpen(str(project / "scene.usda"))
    spec = Sdf.CreatePrimInLayer(layer, "/World/Extra")
    spec.specifier = Sdf.SpecifierDef
    spec.payloadList.Prepend(Sdf.Payload("./extra.usda", "/Extra"))
    extra = Usd.Stage.CreateNew(str(project / "extra.usda"))
    UsdGeom.Xform.Define(extra, "/Extra")
    extra.GetRootLayer().Save()
    layer.Save()
    _refused(project, str(project / "extra.usda"), capsys, "references or payloads")


def test_refuses_a_file_the_fire_setup_reads(project, capsys):
    _refused(project, str(project / "wind" / "breeze.vdb"), capsys, "a file the input reads")


@pytest.mark.parametrize("name", ["fire.abc", "fire.txt", "fire", "fire.usdz"])
def test_refuses_extensions_usd_cannot_write(project, capsys, name):
    _refused(project, str(project / "out" / name), capsys, "USD writes layers only as .usda, .usdc, .usd")
    assert not (project / "out" / name).exists()


def test_refuses_a_cache_folder_holding_inputs(project, capsys):
    # an output named "wind.usda" would replace wind_vdb/ (or a wind_vdb.<run>/ folder)
    for folder in ("wind_vdb", "wind_vdb.run7"):
        shutil.copytree(project / "wind", project / folder)
        layer = Sdf.Layer.FindOrOpen(str(project / "scene.usda"))
        prim = layer.GetPrimAtPath("/World/Fire/Breeze")
        prim.attributes["fire:wind:file"].default = Sdf.AssetPath(f"./{folder}/breeze.vdb")
        layer.Save()
        _refused(project, str(project / "wind.usda"), capsys, f"cache folder {project / folder} holds input files")
        shutil.rmtree(project / folder)


def test_a_refused_output_is_reported_with_the_stage_errors(project, capsys):
    layer = Sdf.Layer.FindOrOpen(str(project / "scene.usda"))
    layer.pseudoRoot.ClearInfo("metersPerUnit")
    layer.Save()
    _refused(project, str(project / "fire.abc"), capsys, "USD writes layers only as")
    code = main(["simulate", str(project / "scene.usda"), "-o", str(project / "fire.abc"), "-q"])
    err = capsys.readouterr().err
    assert code == 1 and "the root layer authors no metersPerUnit" in err
