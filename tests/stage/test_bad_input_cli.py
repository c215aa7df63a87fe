"""Malformed stages through the CLI: each gets a clear refusal.

For every case: ``check``, ``info`` and ``simulate`` exit 1 (``main`` returns,
never raises), the message names the prim and the attribute, nothing is
written and every input file keeps its bytes. Cases that are valid USD run and
give what they should. Scenes: ``tests/bad_scenes.py`` (a plane, a sphere with
wind, a VDB volume), layered as a studio does (scene.usda over asset.usda).
"""
from __future__ import annotations

import shutil

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import bad_scenes
from usdfire import preflight
from usdfire.cli import main


def _open(path):
    stage = Usd.Stage.Open(str(path))
    stage.SetEditTarget(stage.GetRootLayer())
    return stage


def refused(capsys, path, where: str, text: str = "", commands=("check", "info", "simulate")):
    """Every command exits 1 with ``where`` (prim.attribute) and ``text`` on one line; inputs intact."""
    folder = path.parent
    before = bad_scenes.digests(folder)
    out_dir = folder / "out"
    for cmd in commands:
        argv = [cmd, str(path)] + (["-o", str(out_dir / "fire.usda"), "-q"] if cmd == "simulate" else [])
        rc = main(argv)
        cap = capsys.readouterr()
        text_all = cap.out + cap.err
        assert rc == 1, f"{cmd} exited {rc}:\n{text_all}"
        assert "Traceback" not in text_all
        line = next((ln for ln in text_all.splitlines() if where in ln and text in ln), None)
        assert line is not None, f"{cmd}: no line with {where!r} and {text!r}:\n{text_all}"
    assert not out_dir.exists() or not any(out_dir.iterdir()), sorted(out_dir.iterdir())
    assert bad_scenes.digests(folder) == before
    return line


def _scene(tmp_path, kind="plane"):
    return bad_scenes.SCENES[kind](tmp_path / kind)


# -- time metadata ---------------------------------------------------------------------------
@pytest.mark.parametrize("fps", [0.0, -24.0, 1e-9, 1e9, float("nan")])
def test_time_codes_per_second_refused(tmp_path, capsys, fps):
    path = _scene(tmp_path)
    stage = _open(path)
    stage.SetTimeCodesPerSecond(fps)
    stage.GetRootLayer().Save()
    refused(capsys, path, "/.timeCodesPerSecond", "frames per second")


@pytest.mark.parametrize("name,value", [("fire:endTime", float("inf")), ("fire:startTime", float("nan")),
                                        ("fire:endTime", -float("inf"))])
def test_non_finite_frame_range_refused(tmp_path, capsys, name, value):
    path = _scene(tmp_path)
    stage = _open(path)
    stage.GetPrimAtPath("/World/Fire").GetAttribute(name).Set(value)
    stage.GetRootLayer().Save()
    refused(capsys, path, f"/World/Fire.{name}", "must be finite")


def test_million_frames_refused(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    stage.GetPrimAtPath("/World/Fire").GetAttribute("fire:endTime").Set(1.0 + 1e6)
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Fire.fire:endTime", "at most 100000")


@pytest.mark.parametrize("life", [1e30, 3.4e38, 1e-30])
def test_absurd_flame_lifetime_refused(tmp_path, capsys, life):
    path = _scene(tmp_path)
    stage = _open(path)
    stage.GetPrimAtPath("/World/Fire").GetAttribute("fire:flames:lifetime").Set(life)
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Fire.fire:flames:lifetime", "sub-step")


# -- types ---------------------------------------------------------------------------------
@pytest.mark.parametrize("prim,name", [("/World/Plane", "fire:fuel:density"),
                                       ("/World/Fire", "fire:startTime"),
                                       ("/World/Fire", "fire:spread:speed")])
def test_wrong_type_refused(tmp_path, capsys, prim, name):
    path = _scene(tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(path))
    spec = layer.GetPrimAtPath(prim) or Sdf.CreatePrimInLayer(layer, prim)
    if name in spec.properties:
        spec.RemoveProperty(spec.properties[name])
    Sdf.AttributeSpec(spec, name, Sdf.ValueTypeNames.String).default = "lots"
    layer.Save()
    refused(capsys, path, f"{prim}.{name}", "authored as string")


def test_points_as_wrong_array_type_refused(tmp_path, capsys):
    path = _scene(tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(path))
    spec = layer.GetPrimAtPath("/World/Fire/Ignite")
    spec.RemoveProperty(spec.properties["fire:points"])
    Sdf.AttributeSpec(spec, "fire:points", Sdf.ValueTypeNames.FloatArray).default = Vt.FloatArray([0.5, 0.1])
    layer.Save()
    refused(capsys, path, "/World/Fire/Ignite.fire:points", "expected point3f[]")


def test_relationship_authored_as_attribute_refused(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    stage.GetPrimAtPath("/World/Fire").CreateAttribute("fire:fuels", Sdf.ValueTypeNames.String).Set("/World/Plane")
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Fire.fire:fuels", "expected a relationship")


@pytest.mark.parametrize("name", ["primvars:fire:fuelDensity", "primvars:fire:oxygen"])
@pytest.mark.parametrize("how", ["constant-empty", "string[]"])
def test_bad_primvar_refused(tmp_path, capsys, name, how):
    path = _scene(tmp_path)
    stage = _open(path)
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/Plane"))
    if how == "constant-empty":
        pv.CreatePrimvar(name.removeprefix("primvars:"), Sdf.ValueTypeNames.FloatArray,
                         UsdGeom.Tokens.constant).Set(Vt.FloatArray([]))
        text = "0 values with constant interpolation"
    else:
        pv.CreatePrimvar(name.removeprefix("primvars:"), Sdf.ValueTypeNames.StringArray,
                         UsdGeom.Tokens.vertex).Set(Vt.StringArray(["a"] * 25))
        text = "authored as string[]"
    stage.GetRootLayer().Save()
    refused(capsys, path, f"/World/Plane.{name}", text)


def test_indexed_primvar_read_flattened(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/Plane")).CreatePrimvar(
        "fire:fuelDensity", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
    pv.Set(Vt.FloatArray([0.0, 2.0]))
    pv.SetIndices(Vt.IntArray([i % 2 for i in range(25)]))
    stage.GetRootLayer().Save()
    assert main(["check", str(path)]) == 0
    from usdfire.stage.read import read
    fuel = read(path).fuels[0]
    assert fuel.density.tolist() == [float(2 * (i % 2)) for i in range(25)]
    assert main(["simulate", str(path), "-o", str(path.parent / "out" / "fire.usda"), "-q"]) == 0


# -- time samples --------------------------------------------------------------------------
def test_time_sampled_setting_refused(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    attr = stage.GetPrimAtPath("/World/Fire").GetAttribute("fire:spread:speed")
    attr.Set(0.1, 1)
    attr.Set(0.3, 4)
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Fire.fire:spread:speed", "2 time sample(s)")


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_every_wind_speed_sample_validated(tmp_path, capsys, bad):
    path = _scene(tmp_path, "sphere")
    stage = _open(path)
    stage.GetPrimAtPath("/World/Fire/Breeze").GetAttribute("fire:wind:speed").Set(bad, 3)
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Fire/Breeze.fire:wind:speed", "at time 3")


def test_negative_sample_of_a_setting_refused(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    stage.GetPrimAtPath("/World/Plane").GetAttribute("fire:fuel:density").Set(-1.0, 2)
    stage.GetRootLayer().Save()
    line = refused(capsys, path, "/World/Plane.fire:fuel:density")
    assert "time sample" in line or "at time 2" in line


# -- values --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["fire:look:intensity", "fire:look:isovalue", "fire:look:exposure"])
def test_nan_look_refused(tmp_path, capsys, name):
    path = _scene(tmp_path)
    stage = _open(path)
    stage.GetPrimAtPath("/World/Fire").GetAttribute(name).Set(float("nan"))
    stage.GetRootLayer().Save()
    refused(capsys, path, f"/World/Fire.{name}", "finite")


def test_nan_look_colour_refused(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    stage.GetPrimAtPath("/World/Fire").GetAttribute("fire:look:layerColors").Set(
        Vt.Vec3fArray([Gf.Vec3f(1, float("nan"), 0)] * 3))
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Fire.fire:look:layerColors", "non-finite")


def test_huge_fuel_density_refused_with_reason(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    stage.GetPrimAtPath("/World/Plane").GetAttribute("fire:fuel:density").Set(1e30)
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Plane.fire:fuel:density", "<= 1000")


# -- transforms ----------------------------------------------------------------------------
@pytest.mark.parametrize("prim", ["/World/Plane", "/World/Fire/Ignite"])
def test_nan_translate_refused(tmp_path, capsys, prim):
    path = _scene(tmp_path)
    stage = _open(path)
    UsdGeom.Xformable(stage.GetPrimAtPath(prim)).AddTranslateOp(opSuffix="bad").Set(
        Gf.Vec3d(float("nan"), 0, 0))
    stage.GetRootLayer().Save()
    refused(capsys, path, f"{prim}.xformOp:translate:bad", "not finite")


@pytest.mark.parametrize("scale", [(0.0, 0.0, 0.0), (1e-20, 1e-20, 1e-20), (1.0, 0.0, 1.0)])
def test_collapsing_scale_refused(tmp_path, capsys, scale):
    path = _scene(tmp_path)
    stage = _open(path)
    UsdGeom.Xformable(stage.GetPrimAtPath("/World/Plane")).AddScaleOp().Set(Gf.Vec3f(*scale))
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Plane.xformOp:scale", "collapses")


@pytest.mark.parametrize("up", ["X", "up", "y"])
def test_up_axis_must_be_y_or_z(tmp_path, capsys, up):
    path = _scene(tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(path))
    layer.pseudoRoot.SetInfo("upAxis", up)
    layer.Save()
    refused(capsys, path, "/.upAxis", repr(up))


# -- participants --------------------------------------------------------------------------
def test_inactive_fuel_in_fire_fuels_does_not_burn(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    from usdfire.stage.author import apply_fuel
    from usd_helpers import make_grid_mesh
    other = make_grid_mesh(stage, "/World/Other")
    UsdGeom.Xformable(other).AddTranslateOp().Set(Gf.Vec3d(3, 0, 0))
    apply_fuel(other.GetPrim())
    sim = stage.GetPrimAtPath("/World/Fire")
    sim.CreateRelationship("fire:fuels").SetTargets(["/World/Plane", "/World/Other"])
    other.GetPrim().SetActive(False)
    stage.GetRootLayer().Save()
    assert main(["check", str(path)]) == 0
    assert "/World/Other is inactive" in capsys.readouterr().out
    out = path.parent / "out" / "fire.usda"
    assert main(["simulate", str(path), "-o", str(out), "-q"]) == 0
    assert "Other" not in out.read_text()


def test_only_fuel_inactive_refused(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    sim = stage.GetPrimAtPath("/World/Fire")
    sim.CreateRelationship("fire:fuels").SetTargets(["/World/Plane"])
    stage.GetPrimAtPath("/World/Plane").SetActive(False)
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Fire.fire:fuels", "no active prim with FireFuelAPI")


def test_fuel_inside_instance_refused(tmp_path, capsys):
    path = _scene(tmp_path)
    stage = _open(path)
    # a prototype asset referenced twice and instanced; the fire setup targets a proxy
    proto = stage.DefinePrim("/Proto", "Xform")
    from usd_helpers import make_grid_mesh
    from usdfire.stage.author import apply_fuel
    apply_fuel(make_grid_mesh(stage, "/Proto/Render").GetPrim())
    for name in ("A", "B"):
        inst = stage.DefinePrim(f"/World/{name}", "Xform")
        inst.GetReferences().AddInternalReference(proto.GetPath())
        inst.SetInstanceable(True)
    stage.GetPrimAtPath("/World/Fire/Ignite").GetRelationship("fire:target").SetTargets(["/World/A/Render"])
    stage.GetPrimAtPath("/World/Fire").CreateRelationship("fire:fuels").SetTargets(["/World/A/Render"])
    stage.GetRootLayer().Save()
    # the instancing answer, once (usdfire.stage.instancing), naming the instance root and the fix
    refused(capsys, path, "/World/A/Render.apiSchemas", "a fuel inside the instance /World/A (instanceable = true)")


def test_volume_field_targets_missing_prim(tmp_path, capsys):
    path = _scene(tmp_path, "volume")
    stage = _open(path)
    stage.GetPrimAtPath("/World/Log").GetRelationship("field:density").SetTargets(["/World/Nothing"])
    stage.GetRootLayer().Save()
    refused(capsys, path, "/World/Log.field:density", "/World/Nothing does not exist")


# -- files ---------------------------------------------------------------------------------
def _corrupt(path, how):
    data = path.read_bytes()
    if how == "missing":
        path.unlink()
    elif how == "directory":
        path.unlink()
        path.mkdir()
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "other-format":
        path.write_bytes(b"#usda 1.0\n(\n)\n")
    elif how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "bit-flipped":
        i = data.index(b"ScaleTranslateMap")   # the grid's transform type name
        path.write_bytes(data[:i] + bytes(b ^ 0x5A for b in data[i:i + 8]) + data[i + 8:])
    return {"missing": "does not exist", "directory": "is a directory", "empty": "is empty",
            "other-format": "not in that format", "truncated": "corrupt or truncated",
            "bit-flipped": "corrupt or truncated"}[how]


HOW = ["missing", "directory", "empty", "other-format", "truncated", "bit-flipped"]


@pytest.mark.parametrize("how", HOW)
def test_broken_fuel_vdb(tmp_path, capsys, how):
    path = _scene(tmp_path, "volume")
    vdb = path.parent / "fuel.vdb"
    text = _corrupt(vdb, how)
    if how == "missing":
        text = "does not resolve"
    refused(capsys, path, "/World/Log/density.filePath", text)


@pytest.mark.parametrize("how", HOW)
def test_broken_wind_vdb(tmp_path, capsys, how):
    path = _scene(tmp_path, "sphere")
    text = _corrupt(path.parent / "wind.vdb", how)
    if how == "missing":
        text = "needs an existing VDB file"
    refused(capsys, path, "/World/Fire/Field.fire:wind:file", text)


def _sparse_vdb(path, vector):
    import pyopenvdb as vdb
    g = vdb.Vec3SGrid() if vector else vdb.FloatGrid()
    acc = g.getAccessor()
    for ijk in ((0, 0, 0), (3000, 3000, 3000)):
        acc.setValueOn(ijk, (1.0, 0.0, 0.0) if vector else 1.0)
    g.name = "vel" if vector else "density"
    g.transform = vdb.createLinearTransform(voxelSize=0.01)
    vdb.write(str(path), grids=[g])


@pytest.mark.parametrize("kind", ["volume", "sphere"])
def test_sparse_vdb_far_apart_refused_not_densified(tmp_path, capsys, kind):
    path = _scene(tmp_path, kind)
    if kind == "volume":
        _sparse_vdb(path.parent / "fuel.vdb", vector=False)
        where = "/World/Log/density.filePath"
    else:
        _sparse_vdb(path.parent / "wind.vdb", vector=True)
        where = "/World/Fire/Field.fire:wind:file"
    line = refused(capsys, path, where, "2 active voxels")
    assert "2.7e+10 voxels" in line


def test_sublayer_of_random_bytes(tmp_path, capsys):
    path = _scene(tmp_path)
    (path.parent / "asset.usda").write_bytes(bytes(np.random.default_rng(1).integers(0, 256, 4000, np.uint8)))
    refused(capsys, path, "subLayers", "asset.usda")


def test_usda_with_corrupt_bytes_in_a_string_still_reads(tmp_path, capsys):
    path = _scene(tmp_path)
    text = path.read_bytes().replace(b'"usdfire', b'"\xff\xfe usdfire', 1)
    if text == path.read_bytes():   # no such string: put the bytes in a comment
        text = path.read_bytes().replace(b"\n", b"\n# \xff\xfe\xfa\n", 1)
    path.write_bytes(text)
    for cmd in ("check", "info"):
        rc = main([cmd, str(path)])
        cap = capsys.readouterr()
        assert rc in (0, 1) and "Traceback" not in cap.out + cap.err
        if rc == 1:
            assert str(path) in cap.out + cap.err


# -- bounds before work --------------------------------------------------------------------
@pytest.fixture
def sixteen_gib(monkeypatch):
    """The machine has 16 GiB available (the estimates are then the same everywhere)."""
    monkeypatch.setattr(preflight, "available_memory", lambda: 16 * 2 ** 30)


@pytest.mark.parametrize("res", [512, 1024])
def test_huge_fluid_grid_refused_with_numbers_and_forced(tmp_path, capsys, sixteen_gib, res):
    path = _scene(tmp_path)
    stage = _open(path)
    sim = stage.GetPrimAtPath("/World/Fire")
    sim.GetAttribute("fire:fluid:enabled").Set(True)
    sim.GetAttribute("fire:fluid:resolution").Set(Gf.Vec3i(res, res, res))
    stage.GetRootLayer().Save()
    line = refused(capsys, path, "/World/Fire", "exceeds the 16 GiB", commands=("info", "simulate"))
    assert "stable fluids ~" in line and "--force" in line
    assert main(["info", str(path), "--force"]) == 0
    out = capsys.readouterr().out
    assert f"stable fluids: ~" in out and f"{res}×{res}×{res}" in out


@pytest.mark.parametrize("voxel,text", [(1e-3, "exceeds the 16 GiB"), (1e-30, "at most"),
                                        (3.4e38, "voxels across")])
def test_voxel_size_bounded(tmp_path, capsys, sixteen_gib, voxel, text):
    path = _scene(tmp_path, "sphere")
    stage = _open(path)
    stage.GetPrimAtPath("/World/Ball").GetAttribute("fire:fuel:voxelSize").Set(voxel)
    stage.GetRootLayer().Save()
    where = "/World/Fire" if voxel == 1e-3 else "/World/Ball.fire:fuel:voxelSize"
    commands = ("info", "simulate") if voxel == 1e-3 else ("check", "info", "simulate")
    refused(capsys, path, where, text, commands=commands)


def test_info_prints_the_estimate(tmp_path, capsys):
    path = _scene(tmp_path, "volume")
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "preflight: ~" in out and "voxel fire: ~" in out and "sub-steps" in out


# -- outputs -------------------------------------------------------------------------------
def test_non_finite_solver_output_stops_with_solver_and_frame(tmp_path, capsys, monkeypatch):
    import usdfire.surface.pipeline as surface

    real = surface.simulate

    def diverging(inputs, params, sink):
        res = real(inputs, params, sink)
        sink.curves("Fronts/Broken", 3.0, np.array([[0.0, np.nan, 0.0]] * 3), np.array([3]))
        return res

    monkeypatch.setattr(surface, "simulate", diverging)
    path = _scene(tmp_path)
    before = bad_scenes.digests(path.parent)
    assert main(["simulate", str(path), "-o", str(path.parent / "out" / "fire.usda"), "-q"]) == 3  # FAILED
    err = capsys.readouterr().err
    assert "solver 'surface fronts'" in err and "at frame 3" in err and "Fronts/Broken" in err
    assert not (path.parent / "out" / "fire.usda").exists()
    assert bad_scenes.digests(path.parent) == before


def test_render_names_missing_vdbs(tmp_path, capsys):
    path = _scene(tmp_path, "volume")
    out = path.parent / "out" / "fire.usda"
    assert main(["simulate", str(path), "-o", str(out), "-q"]) == 0
    capsys.readouterr()
    (cache,) = out.parent.glob("fire_vdb.*")          # the run's own cache folder (usdfire.stage.layers)
    vdbs = sorted(cache.glob("*.vdb"))
    for v in vdbs[1:]:
        v.unlink()
    rc = main(["render", str(out), "-o", str(tmp_path / "img" / "f.####.png"), "--frames", "1:3",
               "--spp", "1", "--resolution", "8x8"])
    err = capsys.readouterr().err
    assert rc != 0
    for v in vdbs[1:]:
        assert v.name in err
    assert not (tmp_path / "img").exists()
