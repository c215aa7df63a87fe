"""The answers a TD gets for the setups that used to be answered wrongly or not at all.

Each test builds the setup with plain pxr over the bad-input scenes
(``tests/bad_scenes.py``: a fire layer over an asset layer) or the studio
asset, runs the CLI and asserts the exit code and the named prim, file or
bound. Exact strings, no tolerance: these are messages.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

import bad_scenes
from stage.test_bad_input_cli import refused
from usdfire import exitcodes as X
from usdfire.cli import main
from usdfire.model import Grid
from usdfire.stage.author import add_ignition, add_simulation, apply_fuel, new_fire_layer
from usdfire.stage.vdb import write_vdb
from studio.fire_setup import ASSET, PAWN_FUEL


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _edit(path, fn):
    stage = Usd.Stage.Open(str(path))
    stage.SetEditTarget(stage.GetRootLayer())
    fn(stage)
    stage.GetRootLayer().Save()


def test_a_typo_in_fire_fuels_and_fire_target_names_the_path_and_the_close_match(tmp_path, capsys):
    scene = bad_scenes.plane_scene(tmp_path)

    def typo(stage):
        stage.GetPrimAtPath("/World/Fire").CreateRelationship("fire:fuels").SetTargets(["/World/Plnae"])
        stage.GetPrimAtPath("/World/Fire/Ignite").GetRelationship("fire:target").SetTargets(["/World/Plnae"])
    _edit(scene, typo)
    rc, out, _err = _run(capsys, "check", scene)
    assert rc == X.STAGE_ERRORS
    assert ("error: /World/Fire.fire:fuels: target /World/Plnae does not exist; "
            "did you mean /World/Plane?") in out
    assert ("error: /World/Fire/Ignite.fire:target: target /World/Plnae does not exist; "
            "did you mean /World/Plane?") in out
    assert "no active prim with FireFuelAPI" not in out      # the dangling target is the answer
    refused(capsys, scene, "/World/Fire.fire:fuels", "did you mean /World/Plane?")


def test_a_missing_target_without_a_close_match_is_named_alone(tmp_path, capsys):
    scene = bad_scenes.plane_scene(tmp_path)
    _edit(scene, lambda st: st.GetPrimAtPath("/World/Fire/Ignite").GetRelationship("fire:target")
          .SetTargets(["/Elsewhere/Entirely/Something"]))
    rc, out, _err = _run(capsys, "check", scene)
    assert rc == X.STAGE_ERRORS
    assert "error: /World/Fire/Ignite.fire:target: target /Elsewhere/Entirely/Something does not exist\n" in out


def test_an_instanced_fuel_gets_the_instancing_answer_only(tmp_path, capsys):
    stage = new_fire_layer(tmp_path / "scene.usda", over=ASSET)
    spec = Sdf.CreatePrimInLayer(stage.GetRootLayer(), PAWN_FUEL)   # as a DCC exporter writes it
    spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["FireFuelAPI"]))
    add_simulation(stage, "/Set/Fire", fuels=[PAWN_FUEL], start_time=1, end_time=8)
    stage.GetRootLayer().Save()
    rc, out, _err = _run(capsys, "check", tmp_path / "scene.usda")
    assert rc == X.STAGE_ERRORS
    errs = [ln for ln in out.splitlines() if ln.startswith("error: ")]
    assert len(errs) == 1, errs
    assert errs[0].startswith(f"error: {PAWN_FUEL}: inside the instance /Set/PawnA (instanceable = true)")
    assert "non-combustible" not in out and "no FireFuelAPI" not in out


def test_the_authoring_api_names_a_missing_or_unloaded_prim(tmp_path):
    stage = Usd.Stage.Open(str(ASSET), Usd.Stage.LoadNone)       # payloads not loaded
    # the Queen's geometry lives in a payload: nothing is there until it is loaded
    with pytest.raises(ValueError, match=r"apply_fuel: /Set/Queen/Geom/Render is inside the payload of "
                                         r"/Set/Queen.*, which is not loaded: load it first"):
        apply_fuel(stage, "/Set/Queen/Geom/Render", density=1.0)
    with pytest.raises(ValueError, match=r"apply_fuel: the prim given is invalid"):
        apply_fuel(stage.GetPrimAtPath("/Set/Queen/Geom/Render"), density=1.0)
    full = Usd.Stage.Open(str(ASSET))
    with pytest.raises(ValueError, match=r"/Set/King/Geom/Rendr does not exist; did you mean "
                                         r"/Set/King/Geom/Render\?"):
        apply_fuel(full, "/Set/King/Geom/Rendr")
    with pytest.raises(ValueError, match=r"add_ignition: /Set/Kng does not exist; did you mean /Set/King\?"):
        add_ignition(full, "/Set/Fire/Ignite", target="/Set/Kng")
    with pytest.raises(ValueError, match=r"add_simulation: /Nowhere does not exist"):
        add_simulation(full, "/Set/Fire", fuels=["/Nowhere"])


def test_a_seed_far_from_its_target_is_a_warning_naming_both(tmp_path, capsys):
    scene = bad_scenes.plane_scene(tmp_path)          # a 1 m plane, metres
    # the seed typed in centimetres on a metre stage: 50 m away from a plane 1.41 m across
    _edit(scene, lambda st: st.GetPrimAtPath("/World/Fire/Ignite").GetAttribute("fire:points")
          .Set([(50.0, 10.0, 50.0)]))
    rc, out, _err = _run(capsys, "check", scene)
    assert rc == X.OK
    line = next(ln for ln in out.splitlines() if "/World/Fire/Ignite.fire:points" in ln)
    assert line.startswith("warning: /World/Fire/Ignite.fire:points: seed 0 lies ")
    dist = math.dist((50, 10, 50), (1, 0, 1))       # to the plane's corner (1, 0, 1)
    assert f"lies {dist:.3g} m from its target /World/Plane, which is {math.sqrt(2):.3g} m across" in line
    assert "check the seed's units" in line


def test_a_seed_near_its_target_says_nothing(tmp_path, capsys):
    scene = bad_scenes.plane_scene(tmp_path)
    _edit(scene, lambda st: st.GetPrimAtPath("/World/Fire/Ignite").GetAttribute("fire:points")
          .Set([(0.5, 2.0, 0.5)]))          # 2 m above a 1.41 m plane: within 4 sizes
    rc, out, _err = _run(capsys, "check", scene)
    assert rc == X.OK and "fire:points" not in out


def _cm_asset(path, up="Y"):
    from usd_helpers import make_grid_mesh, new_stage

    st = new_stage(path, meters_per_unit=0.01, up=up)
    make_grid_mesh(st, "/World/Plane", size=100.0)
    st.GetRootLayer().Save()


def _bare_fire_layer(tmp_path):
    layer = Sdf.Layer.CreateNew(str(tmp_path / "scene.usda"))   # no metersPerUnit, no upAxis
    layer.subLayerPaths.append("./asset.usda")
    stage = Usd.Stage.Open(layer)
    apply_fuel(stage, "/World/Plane", density=1.0)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Plane", points=[(50, 0, 50)])
    add_simulation(stage, "/World/Fire", spread_speed=0.1, start_time=1, end_time=3)
    layer.Save()
    return tmp_path / "scene.usda"


def test_a_unitless_fire_layer_over_a_cm_y_up_asset_is_accepted(tmp_path, capsys):
    _cm_asset(tmp_path / "asset.usda", up="Y")        # USD's fallbacks: 0.01 m per unit, Y up
    rc, out, _err = _run(capsys, "check", _bare_fire_layer(tmp_path))
    assert rc == X.OK, out
    assert "the root layer authors no" not in out


def test_a_unitless_fire_layer_over_a_z_up_asset_gets_the_exact_message(tmp_path, capsys):
    _cm_asset(tmp_path / "asset.usda", up="Z")
    scene = _bare_fire_layer(tmp_path)
    rc, out, _err = _run(capsys, "check", scene)
    assert rc == X.STAGE_ERRORS
    errs = [ln for ln in out.splitlines() if ln.startswith("error: ")]
    assert errs == [f'error: {scene}.upAxis: the root layer authors no upAxis, so USD uses its fallback '
                    f'"Y", but {tmp_path / "asset.usda"} under it authors upAxis = "Z". Fix: add '
                    'upAxis = "Z" to the root layer\'s metadata (usdfire.stage.author.new_fire_layer'
                    '(path, over=asset) copies it)']


def _poison(path, grid: str, value: float) -> None:
    """Set one active voxel of ``grid`` in the .vdb ``path`` to ``value`` (NaN/inf), as a
    broken export would: usdfire's own writer refuses non-finite values."""
    import pyopenvdb as vdb

    grids, meta = vdb.readAll(str(path))
    g = next(x for x in grids if x.name == grid)
    acc = g.getAccessor()
    ijk = next(iter(g.citerOnValues())).min
    old = acc.getValue(ijk)
    acc.setValueOn(ijk, tuple([value] * len(old)) if isinstance(old, tuple) else value)
    vdb.write(str(path), grids=grids, metadata=meta)


def test_nan_in_a_wind_grid_names_the_file_and_grid(tmp_path, capsys):
    scene = bad_scenes.sphere_scene(tmp_path)
    vdb = next(tmp_path.rglob("*.vdb"))
    _poison(vdb, "vel", float("nan"))
    refused(capsys, scene, ".fire:wind:file", f"grid 'vel' in {vdb} holds non-finite values (NaN/inf)")


def _fuel_vdb(path, values):
    write_vdb(path, {"density": Grid(values.astype(np.float32), 0.04, np.full(3, -0.18))})


def test_nan_in_a_fuel_grid_names_the_file_and_grid(tmp_path, capsys):
    scene = bad_scenes.volume_scene(tmp_path)
    _poison(tmp_path / "fuel.vdb", "density", float("inf"))
    refused(capsys, scene, "/World/Log/density.filePath",
            f"grid 'density' in {tmp_path / 'fuel.vdb'} holds non-finite values (NaN/inf)")


def test_a_fuel_vdb_negative_everywhere_is_refused_by_check_as_by_simulate(tmp_path, capsys):
    scene = bad_scenes.volume_scene(tmp_path)
    _fuel_vdb(tmp_path / "fuel.vdb", np.full((10, 10, 10), -1.0))
    # check, info and simulate all exit 1 on the same line (the voxel fire's own rule)
    refused(capsys, scene, "/World/Log/density.filePath",
            f"the grid 'density' of {tmp_path / 'fuel.vdb'} has negative or non-finite values (min -1; "
            "density is >= 0): the voxel fire refuses it")


def test_info_prints_metres_with_the_stage_units_beside(tmp_path, capsys):
    _cm_asset(tmp_path / "asset.usda", up="Y")
    scene = _bare_fire_layer(tmp_path)
    rc, out, _err = _run(capsys, "info", scene)
    assert rc == X.OK
    assert "metersPerUnit=0.01 (cm)" in out
    # the 100 cm plane: 1 m, with its centimetres beside
    assert ("surface fuel /World/Plane: 25 vertices, 32 triangles, density 1..1, burn 4 s, combustible, "
            "static, bounds [[0.0, 0.0, 0.0], [1.0, 0.0, 1.0]] m = [[0.0, 0.0, 0.0], [100.0, 0.0, 100.0]] cm") in out
    assert "projected [[0.5, 0.0, 0.5]] m = [[50.0, 0.0, 50.0]] cm" in out


def test_the_output_range_follows_the_simulation_when_the_stage_authors_none(tmp_path, capsys):
    scene = bad_scenes.plane_scene(tmp_path)
    for layer in (tmp_path / "scene.usda", tmp_path / "asset.usda"):
        lay = Sdf.Layer.FindOrOpen(str(layer))
        lay.ClearStartTimeCode()
        lay.ClearEndTimeCode()
        lay.Save()
    _edit(scene, lambda st: (st.GetPrimAtPath("/World/Fire").GetAttribute("fire:startTime").Set(10.0),
                             st.GetPrimAtPath("/World/Fire").GetAttribute("fire:endTime").Set(13.0)))
    rc, _out, err = _run(capsys, "simulate", scene, "-o", tmp_path / "fire.usda", "-q")
    assert rc == X.OK, err
    out = Sdf.Layer.FindOrOpen(str(tmp_path / "fire.usda"))
    assert (out.startTimeCode, out.endTimeCode) == (10, 13)


def test_frames_with_a_step_render_every_step_th_frame(tmp_path, capsys, monkeypatch):
    import usdfire.render_job as rcli

    seen = []
    monkeypatch.setattr(rcli, "frame_tasks", lambda job, frames, **kw: seen.extend(frames) or [])
    monkeypatch.setattr(rcli, "missing_vdb_files", lambda *a: [], raising=False)
    monkeypatch.setattr("usdfire.farm.tasks.run_tasks", lambda *a, **kw: [])
    scene = bad_scenes.plane_scene(tmp_path)
    for text, want in (("30:48:6", [30, 36, 42, 48]), ("1-10x4", [1, 5, 9])):
        seen.clear()
        rc, _out, err = _run(capsys, "render", scene, "-o", tmp_path / "f.####.png", "--frames", text)
        assert rc == X.OK, err
        assert seen == want
    with pytest.raises(SystemExit) as exc:
        main(["render", str(scene), "--frames", "1:48:0"])
    assert exc.value.code == X.USAGE
    assert "the frame step 0 must be > 0" in capsys.readouterr().err


def test_a_geomsubset_given_as_a_fuel_is_refused_naming_the_per_vertex_way(tmp_path, capsys):
    scene = bad_scenes.plane_scene(tmp_path)

    def subset(stage):
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Plane"))
        sub = UsdGeom.Subset.CreateGeomSubset(mesh, "Wick", UsdGeom.Tokens.face, [0, 1, 2])
        stage.GetPrimAtPath("/World/Fire").CreateRelationship("fire:fuels").SetTargets([sub.GetPath()])
        stage.GetPrimAtPath("/World/Fire/Ignite").GetRelationship("fire:target").SetTargets([sub.GetPath()])
    _edit(scene, subset)
    refused(capsys, scene, "/World/Plane/Wick.apiSchemas",
            "a GeomSubset cannot be a fuel (its faces are part of the mesh /World/Plane): apply FireFuelAPI "
            "to /World/Plane and give the faces that must not burn no fuel with the per-vertex primvar "
            "primvars:fire:fuelDensity (0 where nothing burns)")
