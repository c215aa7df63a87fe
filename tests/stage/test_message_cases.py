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
    p = _edit(_plane(tmp_path), lambda st: UsdGeom.Xformable(st.GetPrimAtPath("/World/Plane"))
              .AddScaleOp().Set(Gf.Vec3f(1e-8, 1e-8, 1e-8)))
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
    ([1.0] * 24 + [float("nan")], "vertex", "non-finite value (NaN/inf)"),
    ([1.0] * 24 + [1e9], "vertex", "value 1000000000.0 over "),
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
    import usdfire.stage.validate as V

    monkeypatch.setattr(V, "world_matrix", lambda prim: np.full((4, 4), np.nan))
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
    p = _edit(_volume(tmp_path), lambda st: UsdGeom.Xformable(st.GetPrimAtPath("/World/Log"))
              .AddScaleOp().Set(Gf.Vec3f(1e-9, 1e-9, 1e-9)))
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
