"""The studio-style asset (tests/assets/studio) through the CLI: check, simulate, render.

The asset is an assembly of referenced components with payloads, variants,
``Geom/Render`` leaves, catmullClark cages, a texture, a ``.mtlx`` reference
and instanceable pawns, in centimetres with Z up. Its files must be
byte-identical after every command.
"""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from usdfire.cli import main
from usdfire.stage.naming import SOURCE_REL, output_name

from studio.fire_setup import ASSET_DIR, FUELS, PAWN_FUEL, asset_bytes, make_fire_layer


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """(fire setup, output layer, check output, asset bytes before) of one run."""
    d = tmp_path_factory.mktemp("studio")
    before = asset_bytes()
    scene = make_fire_layer(d / "scene.usda", frames=16)
    return d, scene, before


def test_check_passes_with_the_asset_findings_as_warnings(simulated, capsys):
    _d, scene, before = simulated
    assert main(["check", str(scene)]) == 0
    out = capsys.readouterr().out
    assert "0 error(s)" in out
    # the .mtlx reference: a composition error outside the fire setup, named as a missing format
    assert "warning: /Set/Board/Looks/Board: [CompositionError]" in out
    assert "no file format plug-in for .mtlx" in out
    # a shading finding on a fuel is not about fire: a warning too
    assert "warning: /Set/Queen/Geom/Render: [MissingMaterialBindingAPI]" in out
    assert "UsdValidation finding(s) outside the fire setup" in out
    assert asset_bytes() == before


def test_strict_makes_the_asset_findings_errors(simulated, capsys):
    _d, scene, before = simulated
    assert main(["check", str(scene), "--strict"]) == 1
    out = capsys.readouterr().out
    assert "error: /Set/Board/Looks/Board: [CompositionError]" in out
    assert "an error with --strict" in out
    assert asset_bytes() == before


def test_simulate_keeps_each_fuels_fronts_and_ignition_times(simulated, capsys):
    d, scene, before = simulated
    out_layer = d / "fire.usda"
    assert main(["simulate", str(scene), "-o", str(out_layer), "-q"]) == 0
    assert asset_bytes() == before
    stage = Usd.Stage.Open(str(out_layer))
    for fuel in FUELS:
        name = output_name(fuel)
        fronts = stage.GetPrimAtPath(f"/Set/Fire/Fronts/{name}")
        assert fronts.IsA(UsdGeom.BasisCurves), name
        assert [str(t) for t in fronts.GetRelationship(SOURCE_REL).GetTargets()] == [fuel]
        counts = UsdGeom.BasisCurves(fronts).GetCurveVertexCountsAttr()
        assert any(len(counts.Get(t)) for t in counts.GetTimeSamples())
        mesh = stage.GetPrimAtPath(fuel)
        ig = np.asarray(mesh.GetAttribute("primvars:fire:ignitionTime").Get())
        assert ig.shape == (len(UsdGeom.Mesh(mesh).GetPointsAttr().Get()),)
        assert 0 < np.isfinite(ig).sum() < ig.size       # burning, not all burnt in 16 frames
    # the two Render leaves got different names, each with its own front
    names = [output_name(f) for f in FUELS]
    assert len(set(names)) == 2
    a, b = (np.asarray(UsdGeom.BasisCurves(stage.GetPrimAtPath(f"/Set/Fire/Fronts/{n}"))
                       .GetPointsAttr().Get(16)) for n in names)
    assert a[:, 0].mean() < 0 < b[:, 0].mean()           # King at x = -4 cm, Queen at x = +4 cm
    # the assembly's variant selections compose: the Queen is the "small" size, the King "large"
    for piece, scale in (("King", 1.0), ("Queen", 0.8)):
        m = UsdGeom.Xformable(stage.GetPrimAtPath(f"/Set/{piece}/Geom")).GetLocalTransformation()
        assert m[0][0] == pytest.approx(scale)
    # metadata of the asset carried into the output
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)


def test_render_the_burning_asset(simulated, recwarn):
    d, _scene, before = simulated
    out_layer = d / "fire.usda"
    if not out_layer.exists():
        assert main(["simulate", str(d / "scene.usda"), "-o", str(out_layer), "-q"]) == 0
    assert main(["render", str(out_layer), "-o", str(d / "frame.####.png"), "--frames", "12:12",
                 "--spp", "2", "--resolution", "48x32"]) == 0
    img = (d / "frame.0012.png")
    assert img.exists() and img.stat().st_size > 0
    from PIL import Image

    px = np.asarray(Image.open(img), dtype=np.float64)[..., :3]
    bright = px.max(axis=-1)
    assert bright.max() > 200                                  # flames
    assert (px[..., 0] > px[..., 2] + 40).sum() >= 4           # warm-coloured pixels
    msgs = [str(w.message) for w in recwarn.list if "displayColor" in str(w.message)]
    assert len([m for m in msgs if m.startswith("/Set/Board/Looks/Board")]) == 1
    assert asset_bytes() == before


def test_units_error_for_a_bare_sublayer(tmp_path, capsys):
    before = asset_bytes()
    scene = make_fire_layer(tmp_path / "scene.usda", with_metadata=False)
    assert main(["check", str(scene)]) == 1
    out = capsys.readouterr().out
    # USD's fallback 0.01 m per unit is the asset's centimetre: accepted, not a contradiction
    assert ".metersPerUnit: the root layer authors no metersPerUnit" not in out
    assert (f'error: {scene}.upAxis: the root layer authors no upAxis, so USD uses its fallback "Y", '
            f'but {ASSET_DIR / "set.usda"} under it authors upAxis = "Z"') in out
    assert 'Fix: add upAxis = "Z" to the root layer\'s metadata' in out
    assert 'Fix: add upAxis = "Z"' in out
    assert main(["simulate", str(scene), "-o", str(tmp_path / "fire.usda"), "-q"]) == 1
    assert "nothing written" in capsys.readouterr().err
    assert not (tmp_path / "fire.usda").exists()
    assert asset_bytes() == before


def test_fuel_inside_an_instance_is_named_with_the_fix(tmp_path, capsys):
    before = asset_bytes()
    scene = make_fire_layer(tmp_path / "scene.usda", pawn=True, frames=6)
    assert main(["check", str(scene)]) == 1
    out = capsys.readouterr().out
    assert f"error: {PAWN_FUEL}: inside the instance /Set/PawnA (instanceable = true)" in out
    assert "--deinstance" in out
    assert main(["simulate", str(scene), "-o", str(tmp_path / "fire.usda"), "-q"]) == 1
    err = capsys.readouterr().err
    assert "inside the instance /Set/PawnA" in err and "Traceback" not in err
    assert "nothing written" in err and not (tmp_path / "fire.usda").exists()
    # --deinstance: the output layer makes the root non-instanceable, the asset is untouched
    assert main(["check", str(scene), "--deinstance"]) == 0
    capsys.readouterr()
    assert main(["simulate", str(scene), "-o", str(tmp_path / "fire.usda"), "-q", "--deinstance"]) == 0
    assert "deinstanced /Set/PawnA" in capsys.readouterr().out
    layer = Usd.Stage.Open(str(tmp_path / "fire.usda"))
    assert not layer.GetPrimAtPath("/Set/PawnA").IsInstance()
    assert layer.GetPrimAtPath("/Set/PawnB").IsInstance()         # the other pawn stays instanced
    assert layer.GetPrimAtPath(PAWN_FUEL).GetAttribute("primvars:fire:ignitionTime").HasValue()
    assert asset_bytes() == before


def test_apply_fuel_inside_an_instance_names_the_root():
    from usdfire.stage.author import apply_fuel
    from studio.fire_setup import ASSET

    stage = Usd.Stage.Open(str(ASSET))
    with pytest.raises(ValueError, match="inside the instance /Set/PawnA"):
        apply_fuel(stage.GetPrimAtPath(PAWN_FUEL), density=1.0)


def test_fuel_the_asset_put_inside_an_instance(tmp_path, capsys):
    """FireFuelAPI authored by the asset in an instanced component (the shared prototype)."""
    from usdfire.stage.author import add_ignition, add_simulation, apply_fuel, new_fire_layer
    from usd_helpers import make_grid_mesh

    comp = Usd.Stage.CreateNew(str(tmp_path / "comp.usda"))
    UsdGeom.Xform.Define(comp, "/Comp")
    apply_fuel(make_grid_mesh(comp, "/Comp/Render", n=6).GetPrim(), density=1.0)
    comp.SetDefaultPrim(comp.GetPrimAtPath("/Comp"))
    comp.GetRootLayer().Save()
    asm = Usd.Stage.CreateNew(str(tmp_path / "asm.usda"))
    UsdGeom.Xform.Define(asm, "/World")
    part = asm.DefinePrim("/World/A")
    part.GetReferences().AddReference("./comp.usda")
    part.SetInstanceable(True)
    asm.SetDefaultPrim(asm.GetPrimAtPath("/World"))
    UsdGeom.SetStageMetersPerUnit(asm, 1.0)
    UsdGeom.SetStageUpAxis(asm, UsdGeom.Tokens.y)
    asm.SetStartTimeCode(1)
    asm.SetEndTimeCode(4)
    asm.GetRootLayer().Save()
    stage = new_fire_layer(tmp_path / "scene.usda", over=tmp_path / "asm.usda")
    add_ignition(stage, "/World/Fire/Ignite", target="/World/A/Render", points=[(0.5, 0, 0.5)])
    add_simulation(stage, "/World/Fire", spread_speed=1.0, flames_enabled=False, end_time=12)
    stage.GetRootLayer().Save()
    before = {p.name: p.read_bytes() for p in (tmp_path / "comp.usda", tmp_path / "asm.usda")}
    scene, out = str(tmp_path / "scene.usda"), str(tmp_path / "fire.usda")
    assert main(["check", scene]) == 1
    assert "a fuel inside the instance /World/A" in capsys.readouterr().out
    assert main(["simulate", scene, "-o", out, "-q"]) == 1
    err = capsys.readouterr().err
    assert "inside the instance /World/A" in err and "Traceback" not in err
    assert main(["simulate", scene, "-o", out, "-q", "--deinstance"]) == 0
    result = Usd.Stage.Open(out)
    ig = np.asarray(result.GetPrimAtPath("/World/A/Render").GetAttribute("primvars:fire:ignitionTime").Get())
    assert np.isfinite(ig).any()
    assert {p.name: p.read_bytes() for p in (tmp_path / "comp.usda", tmp_path / "asm.usda")} == before
