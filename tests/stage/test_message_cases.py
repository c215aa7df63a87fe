"""One bad setup per catalogued message that no other test produces (docs/messages.md).

Each case mutates one of the bad-input scenes (``tests/bad_scenes.py``) the
way a broken export or a hand edit would, runs ``usdfire check`` and asserts
the exit code and the line naming the prim, the attribute and the message.
The few messages that only a USD failure can produce (a stage that opens as
nothing, a validator that raises) are reached by making that call fail.
Exact strings, no tolerance: these are messages.
"""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdVol, Vt

import bad_scenes
from usdfire import exitcodes as X
from usdfire.cli import main


def _open(path):
    stage = Usd.Stage.Open(str(path))
    stage.SetEditTarget(stage.GetRootLayer())
    return stage


def _check(capsys, path, where, text, rc=X.STAGE_ERRORS, argv=()):
    code = main(["check", str(path), *argv])
    cap = capsys.readouterr()
    lines = (cap.out + cap.err).splitlines()
    assert code == rc, "\n".join(lines)
    hit = [ln for ln in lines if where in ln and text in ln]
    assert hit, f"no line with {where!r} and {text!r}:\n" + "\n".join(lines)
    return hit[0]


def _plane(tmp_path):
    return bad_scenes.plane_scene(tmp_path / "plane")


def _edit(path, fn):
    st = _open(path)
    fn(st)
    st.GetRootLayer().Save()
    return path


def _set(path, prim, attr, value, type_name=None):
    def fn(st):
        p = st.GetPrimAtPath(prim)
        a = p.GetAttribute(attr) if type_name is None else p.CreateAttribute(attr, type_name)
        a.Set(value)
    return _edit(path, fn)


def _scaled(path, prim, factor):
    return _edit(path, lambda st: UsdGeom.Xformable(st.GetPrimAtPath(prim)).AddScaleOp().Set(
        Gf.Vec3f(factor, factor, factor)))


def _mesh(path, **attrs):
    def fn(st):
        m = UsdGeom.Mesh(st.GetPrimAtPath("/World/Plane"))
        for name, value in attrs.items():
            m.GetPrim().GetAttribute(name).Set(value)
    return _edit(path, fn)


# -- meshes ------------------------------------------------------------------------------
def test_face_with_two_vertices(tmp_path, capsys):
    p = _mesh(_plane(tmp_path), faceVertexCounts=Vt.IntArray([2] + [4] * 7 + [3] * 16))
    _check(capsys, p, "/World/Plane.faceVertexCounts", "face with 2 vertices (need >= 3)")


def test_mesh_without_faces(tmp_path, capsys):
    p = _mesh(_plane(tmp_path), faceVertexCounts=Vt.IntArray(), faceVertexIndices=Vt.IntArray())
    _check(capsys, p, "/World/Plane.faceVertexCounts", "mesh has no faces")


def test_mesh_vanishingly_small(tmp_path, capsys):
    p = _scaled(_plane(tmp_path), "/World/Plane", 1e-8)
    _check(capsys, p, "/World/Plane.points", "m across in world space (under 1e-06 m)")


def test_mesh_far_from_the_origin(tmp_path, capsys):
    p = _mesh(_plane(tmp_path), points=Vt.Vec3fArray([Gf.Vec3f(x * 1e8, 0, z * 1e8) for z in range(5)
                                                      for x in range(5)]))
    _check(capsys, p, "/World/Plane.points", "m from the origin (over 1e+07 m): check its transform")


def _primvar(path, name, values, interp="vertex", indices=None):
    def fn(st):
        pv = UsdGeom.PrimvarsAPI(st.GetPrimAtPath("/World/Plane")).CreatePrimvar(
            name.removeprefix("primvars:"), Sdf.ValueTypeNames.FloatArray, interp)
        pv.Set(Vt.FloatArray(values))
        if indices is not None:
            pv.SetIndices(Vt.IntArray(indices))
    return _edit(path, fn)


@pytest.mark.parametrize("values, interp, text", [
    ([1.0] * 24, "vertex", "24 values for 25 points (vertex interpolation)"),
    ([1.0] * 25, "uniform", "interpolation 'uniform' not supported (use vertex or constant)"),
    ([1.0] * 24 + [float("nan")], "vertex", "value nan at index 24 must be finite"),
    ([1.0] * 24 + [1e9], "vertex", "value 1000000000.0 at index 24 must be finite and >= 0 and <= 1000"),
])
def test_fuel_primvar(tmp_path, capsys, values, interp, text):
    p = _primvar(_plane(tmp_path), "primvars:fire:fuelDensity", values, interp)
    _check(capsys, p, "/World/Plane.primvars:fire:fuelDensity", text)


def test_fuel_primvar_that_cannot_be_flattened(tmp_path, capsys, monkeypatch):
    p = _primvar(_plane(tmp_path), "primvars:fire:fuelDensity", [1.0] * 25)
    import usdfire.stage.typed as typed

    def broken(prim, name, *a, **k):
        raise RuntimeError("ComputeFlattened failed")
    monkeypatch.setattr(typed, "flattened_primvar", broken)
    _check(capsys, p, "/World/Plane.primvars:fire:fuelDensity", "cannot be read: ComputeFlattened failed")


def test_mesh_points_that_cannot_be_read(tmp_path, capsys, monkeypatch):
    p = _plane(tmp_path)

    def broken(self):
        raise RuntimeError("bad crate data")
    monkeypatch.setattr(UsdGeom.Mesh, "GetPointsAttr", broken)
    _check(capsys, p, "/World/Plane.points", "mesh cannot be read: bad crate data")


def test_animated_primvar_indices(tmp_path, capsys):
    def fn(st):
        pv = UsdGeom.PrimvarsAPI(st.GetPrimAtPath("/World/Plane")).CreatePrimvar(
            "fire:fuelDensity", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
        pv.Set(Vt.FloatArray([1.0]))
        pv.CreateIndicesAttr().Set(Vt.IntArray([0] * 25), 1.0)
        pv.CreateIndicesAttr().Set(Vt.IntArray([0] * 25), 2.0)
    p = _edit(_plane(tmp_path), fn)
    _check(capsys, p, "/World/Plane.primvars:fire:fuelDensity:indices",
           "has 2 time sample(s); the indices must not be animated")


def test_misspelt_fire_property_is_a_warning(tmp_path, capsys):
    p = _set(_plane(tmp_path), "/World/Plane", "fire:fuel:densty", 1.0, Sdf.ValueTypeNames.Float)
    _check(capsys, p, "/World/Plane.fire:fuel:densty", "not a usdFire property of this prim (misspelt?); "
           "ignored", rc=X.OK)


def test_world_transform_not_finite(tmp_path, capsys, monkeypatch):
    p = _plane(tmp_path)
    import usdfire.stage.validate_geometry as G

    monkeypatch.setattr(G, "_world_matrix", lambda prim: np.full((4, 4), np.nan))
    _check(capsys, p, "/World/Plane.xformOpOrder", "the world transform is not finite")


# -- fuels -------------------------------------------------------------------------------
def test_fuel_api_on_a_scope(tmp_path, capsys):
    def fn(st):
        s = st.DefinePrim("/World/Group", "Scope")
        s.ApplyAPI("FireFuelAPI")
        st.GetPrimAtPath("/World/Fire").CreateRelationship("fire:fuels").SetTargets(
            ["/World/Plane", "/World/Group"])
    p = _edit(_plane(tmp_path), fn)
    _check(capsys, p, "/World/Group.apiSchemas", "FireFuelAPI on a Scope prim; it must be a Mesh or a Volume")


def test_fuel_primvars_on_a_volume_are_a_warning(tmp_path, capsys):
    path = bad_scenes.volume_scene(tmp_path / "volume")
    p = _set(path, "/World/Log", "primvars:fire:fuelDensity", Vt.FloatArray([1.0]), Sdf.ValueTypeNames.FloatArray)
    _check(capsys, p, "/World/Log.primvars:fire:fuelDensity",
           "per-vertex fuel primvars apply to meshes; ignored on a Volume", rc=X.OK)


def test_fuel_that_is_an_instance_itself(tmp_path, capsys):
    def fn(st):
        UsdGeom.Mesh.Define(st, "/Proto/Log")
        inst = st.DefinePrim("/World/Inst", "Mesh")
        inst.GetReferences().AddInternalReference("/Proto/Log")
        inst.SetInstanceable(True)
        inst.ApplyAPI("FireFuelAPI")
        st.GetPrimAtPath("/World/Fire").CreateRelationship("fire:fuels").SetTargets(["/World/Plane", "/World/Inst"])
    p = _edit(_plane(tmp_path), fn)
    _check(capsys, p, "/World/Inst.instanceable", "the fuel is inside an instance (or is one)")


def _volume(tmp_path):
    return bad_scenes.volume_scene(tmp_path / "volume")


def test_volume_without_its_field(tmp_path, capsys):
    p = _edit(_volume(tmp_path), lambda st: st.GetPrimAtPath("/World/Log").GetRelationship("field:density")
              .SetTargets([]))
    _check(capsys, p, "/World/Log.field:density", "volume fuel has no field named 'density' "
           "(fire:fuel:densityField)")


def test_volume_field_that_is_not_a_vdb_asset(tmp_path, capsys):
    def fn(st):
        st.DefinePrim("/World/NotVdb", "Xform")
        st.GetPrimAtPath("/World/Log").GetRelationship("field:density").SetTargets(["/World/NotVdb"])
    p = _edit(_volume(tmp_path), fn)
    _check(capsys, p, "/World/Log.field:density", "target /World/NotVdb is a Xform, not an OpenVDBAsset")


def test_volume_field_file_time_sampled(tmp_path, capsys):
    def fn(st):
        a = UsdVol.OpenVDBAsset(st.GetPrimAtPath("/World/Log/density")).GetFilePathAttr()
        a.Set(Sdf.AssetPath("./fuel.vdb"), 1.0)
    p = _edit(_volume(tmp_path), fn)
    _check(capsys, p, "/World/Log/density.filePath", "is time-sampled; a fuel's density is read once")


def test_volume_field_file_cannot_be_read(tmp_path, capsys, monkeypatch):
    p = _volume(tmp_path)

    def broken(self):
        class A:
            def Get(self_inner):
                raise RuntimeError("unreadable asset value")

            def GetNumTimeSamples(self_inner):
                return 0
        return A()
    monkeypatch.setattr(UsdVol.OpenVDBAsset, "GetFilePathAttr", broken)
    _check(capsys, p, "/World/Log/density.filePath", "cannot be read: unreadable asset value")


def _vdb(path, data, h=0.04, origin=-0.18):
    from usdfire.model import Grid
    from usdfire.stage.vdb import write_vdb

    write_vdb(path, {"density": Grid(np.asarray(data, np.float32), h, np.full(3, origin))})


def test_volume_grid_far_from_the_origin(tmp_path, capsys):
    p = _volume(tmp_path)
    _vdb(p.parent / "fuel.vdb", np.full((4, 4, 4), 0.8), origin=2e7)
    _check(capsys, p, "/World/Log/density.filePath", "lies 2e+07 m from the origin in world space")


def test_volume_grid_with_vanishing_voxels(tmp_path, capsys):
    p = _scaled(_volume(tmp_path), "/World/Log", 1e-9)
    _check(capsys, p, "/World/Log/density.filePath", "m wide in world space: check the prim's scale")


def test_volume_grid_of_the_wrong_type(tmp_path, capsys):
    from usdfire.model import Grid
    from usdfire.stage.vdb import write_vdb

    p = _volume(tmp_path)
    write_vdb(p.parent / "fuel.vdb", {"density": Grid(np.ones((4, 4, 4, 3), np.float32), 0.04, np.zeros(3))})
    _check(capsys, p, "/World/Log/density.fieldName", "grid 'density' in ")


def test_non_uniform_vdb_voxels(tmp_path, capsys, monkeypatch):
    import usdfire.stage.files as files

    p = _volume(tmp_path)
    real = files.vdb_grid_info

    def stretched(*a, **k):
        from dataclasses import replace
        return {n: replace(g, voxel_size=(0.04, 0.04, 0.08)) for n, g in real(*a, **k).items()}
    monkeypatch.setattr(files, "vdb_grid_info", stretched)
    _check(capsys, p, "/World/Log/density.filePath", "non-uniform voxel size (0.04, 0.04, 0.08) is not supported")


def test_corrupt_vdb(tmp_path, capsys):
    p = _volume(tmp_path)
    data = (p.parent / "fuel.vdb").read_bytes()
    (p.parent / "fuel.vdb").write_bytes(data[: len(data) // 2])
    _check(capsys, p, "/World/Log/density.filePath", "is corrupt or truncated")


def test_vdb_path_that_is_not_a_regular_file(tmp_path, capsys):
    import os

    p = _volume(tmp_path)
    (p.parent / "fuel.vdb").unlink()
    os.mkfifo(p.parent / "fuel.vdb")
    _check(capsys, p, "/World/Log/density.filePath", "is not a regular file")


def test_vdb_that_cannot_be_read(tmp_path, capsys, monkeypatch):
    import usdfire.stage.files as files

    p = _volume(tmp_path)

    import builtins

    def denied(path, *a, **k):
        if str(path).endswith(".vdb"):
            raise PermissionError(13, "Permission denied")
        return builtins.open(path, *a, **k)
    monkeypatch.setattr(files, "open", denied, raising=False)     # as for a file of another user
    _check(capsys, p, "/World/Log/density.filePath", "cannot be read: Permission denied")


def test_vdb_whose_voxels_cannot_be_read(tmp_path, capsys, monkeypatch):
    import usdfire.stage.files as files

    p = _volume(tmp_path)

    def broken(*a, **k):
        raise RuntimeError("tree data truncated")
    monkeypatch.setattr(files, "_vdb_grids", broken)
    _check(capsys, p, "/World/Log/density.filePath", "is corrupt or truncated: cannot be read "
           "(RuntimeError: tree data truncated)")


# -- ignitions ---------------------------------------------------------------------------
def test_ignition_with_two_targets(tmp_path, capsys):
    p = _edit(_plane(tmp_path), lambda st: st.GetPrimAtPath("/World/Fire/Ignite").GetRelationship(
        "fire:target").SetTargets(["/World/Plane", "/World/Fire"]))
    _check(capsys, p, "/World/Fire/Ignite.fire:target", "needs exactly one target, has 2")


@pytest.mark.parametrize("points, text", [
    ([], "no ignition points"),
    ([(float("nan"), 0.0, 0.0)], "non-finite point (NaN/inf)"),
    ([(3e7, 0.0, 0.0)], "a seed lies 3e+07 m from the origin (over 1e+07 m)"),
])
def test_ignition_points(tmp_path, capsys, points, text):
    p = _set(_plane(tmp_path), "/World/Fire/Ignite", "fire:points", Vt.Vec3fArray([Gf.Vec3f(*q) for q in points]))
    _check(capsys, p, "/World/Fire/Ignite.fire:points", text)


# -- the simulation prim -----------------------------------------------------------------
def _sim(path, name, value, type_name=None):
    return _set(path, "/World/Fire", name, value, type_name)


@pytest.mark.parametrize("name, value, where, text", [
    ("fire:fluid:boundary", "bouncy", "fire:fluid:boundary", "value 'bouncy' is not one of ['fixed', 'periodic']"),
    ("fire:flames:segments", 65, "fire:flames:segments", "value 65 must be finite and in [1, 64]"),
    ("fire:fluid:resolution", Gf.Vec3i(2, 64, 64), "fire:fluid:resolution",
     "value (2, 64, 64) each component must be finite and in [8, 1024]"),
    ("fire:fluid:domainMin", Gf.Vec3d(0, 0, 0), "fire:fluid:domainMax",
     "fire:fluid:domainMin and domainMax must be authored together"),
])
def test_simulation_settings(tmp_path, capsys, name, value, where, text):
    p = _sim(_plane(tmp_path), name, value)
    _check(capsys, p, f"/World/Fire.{where}", text)


@pytest.mark.parametrize("lo, hi, text", [
    ((0, 0, 0), (1, float("inf"), 1), "fire:fluid:domainMin/domainMax must be finite"),
    ((0, 0, 0), (1, -1, 1), "domainMax (1.0, -1.0, 1.0) must exceed domainMin (0.0, 0.0, 0.0)"),
])
def test_fluid_domain(tmp_path, capsys, lo, hi, text):
    p = _sim(_plane(tmp_path), "fire:fluid:domainMin", Gf.Vec3d(*lo))
    p = _sim(p, "fire:fluid:domainMax", Gf.Vec3d(*hi))
    _check(capsys, p, "/World/Fire.fire:fluid:domainMax", text)


@pytest.mark.parametrize("name, value, text", [
    ("fire:look:layerColors", Vt.Vec3fArray([Gf.Vec3f(-1, 0, 0), Gf.Vec3f(1, 1, 1), Gf.Vec3f(1, 1, 1)]),
     "negative colour component -1.0"),
    ("fire:look:layerThresholds", Vt.FloatArray([float("nan"), 0.5, 0.2]), "non-finite threshold (NaN/inf)"),
])
def test_look(tmp_path, capsys, name, value, text):
    p = _sim(_plane(tmp_path), name, value)
    _check(capsys, p, f"/World/Fire.{name}", text)


def test_look_colours_without_as_many_thresholds(tmp_path, capsys):
    p = _sim(_plane(tmp_path), "fire:look:layerColors", Vt.Vec3fArray([Gf.Vec3f(1, 1, 1)] * 5))
    _check(capsys, p, "/World/Fire.fire:look:layer", "3 thresholds for 5 colours of fire:look:layerColors "
           "(need the same, >= 1) (no layerThresholds authored)")


def test_two_simulations_warn_and_a_wrong_sim_path_is_refused(tmp_path, capsys):
    p = _edit(_plane(tmp_path), lambda st: st.DefinePrim("/World/Fire2", "FireSimulation"))
    _check(capsys, p, "/World/Fire", "2 FireSimulation prims; choose one with --sim", rc=X.OK)
    _check(capsys, p, "/World/Nope", "no FireSimulation prim at this path", argv=("--sim", "/World/Nope"))


def test_inactive_simulation(tmp_path, capsys):
    p = _edit(_plane(tmp_path), lambda st: st.GetPrimAtPath("/World/Fire").SetActive(False))
    _check(capsys, p, "/World/Fire.active", "the FireSimulation is inactive (active = false)")


# -- winds -------------------------------------------------------------------------------
def _sphere(tmp_path):
    return bad_scenes.sphere_scene(tmp_path / "sphere")


def test_wind_type_not_known(tmp_path, capsys):
    p = _set(_sphere(tmp_path), "/World/Fire/Breeze", "fire:wind:type", "gusty")
    _check(capsys, p, "/World/Fire/Breeze.fire:wind:type", "value 'gusty' is not one of")


def test_wind_direction_zero_in_world_space(tmp_path, capsys, monkeypatch):
    # a transform that keeps the prim finite and invertible for the check but maps the
    # direction to zero cannot be authored; the world-space test is reached by its matrix
    import usdfire.stage.validate_fuel as V

    p = _sphere(tmp_path)
    real = V.check_transform

    def flat(prim, mpu, *, invertible):
        out, m = real(prim, mpu, invertible=invertible)
        if str(prim.GetPath()) == "/World/Fire/Breeze" and m is not None:
            m = m.copy()
            m[:3, 0] = 0.0       # x (the breeze's direction) to zero
        return out, m
    monkeypatch.setattr(V, "check_transform", flat)
    _check(capsys, p, "/World/Fire/Breeze.fire:wind:direction", "is zero in world space")


def test_wind_field_grid_not_vec3_when_read(tmp_path, capsys, monkeypatch):
    import usdfire.stage.files as files
    from usdfire.model import Grid
    from usdfire.stage.vdb import write_vdb

    p = _sphere(tmp_path)
    monkeypatch.setattr(files, "vdb_problems", lambda *a, **k: [])       # past check, to the reader
    write_vdb(p.parent / "wind.vdb", {"vel": Grid(np.ones((6, 6, 6), np.float32), 0.25, np.full(3, -0.6))})
    code = main(["info", str(p)])
    err = capsys.readouterr().err
    assert code == X.STAGE_ERRORS
    assert "/World/Fire/Field.fire:wind:fieldName: grid 'vel' in " in err and "is not a vec3 grid" in err


def test_volume_vdb_that_stops_resolving_before_it_is_read(tmp_path, capsys, monkeypatch):
    import usdfire.stage.read as R
    from usdfire.stage.validate import StageError

    p = _volume(tmp_path)
    monkeypatch.setattr(R, "_resolve_field_file", lambda field, time: "")
    code = main(["info", str(p)])        # the memory estimate reads the grid's metadata first
    err = capsys.readouterr().err
    assert code == X.STAGE_ERRORS
    assert "error: /World/Log/density.filePath: the VDB file path does not resolve to a file" in err
    with pytest.raises(StageError, match="the VDB of field 'density' of /World/Log does not resolve"):
        st = Usd.Stage.Open(str(p))
        R.read_volume(st.GetPrimAtPath("/World/Log"))


def test_mesh_that_cannot_be_voxelised(tmp_path, capsys, monkeypatch):
    import usdfire.fields.voxelize as vox

    p = _sphere(tmp_path)
    p = _set(p, "/World/Ball", "fire:fuel:voxelSize", 0.05)

    def refuse(*a, **k):
        raise ValueError("voxelize_mesh: the grid would hold 2e+10 voxels")
    monkeypatch.setattr(vox, "voxelize_mesh", refuse)
    code = main(["info", str(p)])
    err = capsys.readouterr().err
    assert code == X.STAGE_ERRORS
    assert ("/World/Ball.fire:fuel:voxelSize: value 0.05 asks to burn this mesh as a volume, but the grid "
            "would hold 2e+10 voxels") in err


# -- layers, stages, outputs -------------------------------------------------------------
def test_sublayer_that_cannot_be_opened(tmp_path, capsys, monkeypatch):
    p = _plane(tmp_path)
    monkeypatch.setattr(Sdf.Layer, "FindOrOpen", staticmethod(lambda *a, **k: None))
    _check(capsys, p, ".subLayers", "asset.usda cannot be opened")


def test_sublayer_whose_parser_fails(tmp_path, capsys):
    p = _plane(tmp_path)
    (p.parent / "asset.usda").write_text('#usda 1.0\ndef Xform "World" {\n  float x = \n')
    _check(capsys, p, ".subLayers", "asset.usda cannot be read: ")


def test_a_stage_usd_opens_as_nothing(tmp_path, capsys, monkeypatch):
    p = _plane(tmp_path)
    monkeypatch.setattr(Usd.Stage, "Open", staticmethod(lambda *a, **k: None))
    _check(capsys, p, str(p), "cannot open stage")


def test_a_validator_that_raises(tmp_path, capsys, monkeypatch):
    import usdfire.stage.validate_usd as V

    p = _plane(tmp_path)

    def boom(*a, **k):
        raise RuntimeError("composition error in a validator")
    monkeypatch.setattr(V, "usd_validation_problems", boom)
    _check(capsys, p, "/", "USD validation failed: composition error in a validator")


def test_output_that_is_a_folder(tmp_path, capsys):
    p = _plane(tmp_path)
    (tmp_path / "out.usda").mkdir()
    code = main(["simulate", str(p), "-o", str(tmp_path / "out.usda"), "-q"])
    assert code == X.STAGE_ERRORS
    assert "output is an existing folder; name a layer file in it" in capsys.readouterr().err


def test_verbose_check_lists_usd_diagnostics(tmp_path, capsys):
    p = _plane(tmp_path)
    _edit(p, lambda st: st.DefinePrim("/World/Prop").GetReferences().AddReference("./nowhere.usda"))
    _check(capsys, p, "/", "USD warning in _ReportErrors: In </World/Prop>: Could not open asset", rc=X.OK,
           argv=("--verbose",))


def test_a_value_that_does_not_convert(tmp_path, capsys, monkeypatch):
    import usdfire.stage.typed as typed

    p = _plane(tmp_path)
    real_get, real_convert = typed.get, typed.convert

    def bad_get(prim, name, *a, **k):
        if name == "fire:fuel:voxelSize":
            raise ValueError("could not convert 'x'")
        return real_get(prim, name, *a, **k)

    def bad_convert(want, v):
        if want == "real" and v == pytest.approx(0.1):
            raise ValueError("not a float")
        return real_convert(want, v)
    monkeypatch.setattr(typed, "get", bad_get)
    monkeypatch.setattr(typed, "convert", bad_convert)
    _check(capsys, p, "/World/Plane.fire:fuel:voxelSize", "value cannot be read as its type: could not convert")
    _check(capsys, p, "/World/Fire.fire:spread:speed", "cannot be read: not a float")


def test_wedge_messages(tmp_path, capsys, monkeypatch):
    from usdfire.stage.validate import StageError
    from usdfire.stage.query import require_simulation as find_simulation
    from usdfire.stage.wedge_layer import build_wedge_layer

    p = bad_scenes.plane_scene(tmp_path / "plane")
    st = Usd.Stage.Open(str(p))
    with pytest.raises(StageError, match="no FireSimulation prim at this path"):
        find_simulation(st, "/World/Nope")
    bare = Usd.Stage.CreateInMemory()
    with pytest.raises(StageError, match="no FireSimulation prim on the stage: nothing to vary"):
        find_simulation(bare, None, ": nothing to vary")
    with pytest.raises(StageError, match="cannot open the stage's root layer"):
        build_wedge_layer(tmp_path / "gone.usda", tmp_path / "w.usda", "/World/Fire", {})


def test_check_of_a_stage_opened_without_its_payloads_names_the_payload(tmp_path):
    """check() on a stage a script opened with LoadNone (the CLI loads everything)."""
    from studio.fire_setup import make_fire_layer
    from usdfire.stage.validate import check

    scene = make_fire_layer(tmp_path / "scene.usda", frames=4)
    st = Usd.Stage.Open(str(scene), Usd.Stage.LoadNone)
    found = [str(p) for p in check(st)]
    assert ("error: /Set/Queen/Geom/Render: the fuel /Set/Queen/Geom/Render is inside the payload "
            "of /Set/Queen, which is not loaded: load it first (stage.Load('/Set/Queen'), or open the stage "
            "with Usd.Stage.LoadAll)") in found
    assert not [f for f in found if f.startswith("error: /Set/Queen/Geom/Render.")]   # that answer only
    # a target that is not on the stage at all, inside the unloaded payload
    st.GetPrimAtPath("/Set/Fire/IgniteKing").GetRelationship("fire:target").SetTargets(["/Set/Queen/Geom/Gone"])
    found = [str(p) for p in check(st)]
    assert ("error: /Set/Fire/IgniteKing.fire:target: target /Set/Queen/Geom/Gone is inside the payload of "
            "/Set/Queen, which is not loaded: load it first (stage.Load('/Set/Queen'), or open the stage "
            "with Usd.Stage.LoadAll)") in found
