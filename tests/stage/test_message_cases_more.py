"""More of the catalogue's cases (see ``test_message_cases.py``): what the fuzz suite
finds only now and then, made certain, and fuels over time. Exact strings."""
from __future__ import annotations

from pxr import Gf, UsdGeom, Vt

from stage.test_message_cases import _check, _edit, _mesh, _plane, _primvar, _set, _sim, _sphere, _volume


# -- what the fuzz suite finds only now and then, made certain ---------------------------
def test_wind_field_grid_that_is_not_in_the_file(tmp_path, capsys):
    p = _set(_sphere(tmp_path), "/World/Fire/Field", "fire:wind:fieldName", "velocity")
    _check(capsys, p, "/World/Fire/Field.fire:wind:fieldName", "grid 'velocity' not in ")
    _check(capsys, p, "/World/Fire/Field.fire:wind:fieldName", "(has ['vel'])")


def test_look_thresholds_and_colours_of_different_counts(tmp_path, capsys):
    p = _sim(_plane(tmp_path), "fire:look:layerColors", Vt.Vec3fArray([Gf.Vec3f(1, 1, 1)] * 2))
    p = _sim(p, "fire:look:layerThresholds", Vt.FloatArray([9.0, 5.0, 2.0]))
    _check(capsys, p, "/World/Fire.fire:look:layerThresholds", "3 thresholds for 2 colours of "
           "fire:look:layerColors (need the same, >= 1)")


def test_mesh_without_points(tmp_path, capsys):
    p = _mesh(_plane(tmp_path), points=Vt.Vec3fArray())
    _check(capsys, p, "/World/Plane.points", "mesh has no points")


def test_listed_fuel_without_the_fuel_api(tmp_path, capsys):
    def fn(st):
        UsdGeom.Mesh.Define(st, "/World/Bare")
        st.GetPrimAtPath("/World/Fire").CreateRelationship("fire:fuels").SetTargets(["/World/Plane", "/World/Bare"])
    p = _edit(_plane(tmp_path), fn)
    _check(capsys, p, "/World/Bare.apiSchemas", "listed in fire:fuels but has no FireFuelAPI")


def test_primvar_indices_past_their_values(tmp_path, capsys):
    p = _primvar(_plane(tmp_path), "primvars:fire:fuelDensity", [1.0, 0.5], indices=[0, 1, 7] + [0] * 22)
    _check(capsys, p, "/World/Plane.primvars:fire:fuelDensity",
           "has no usable values (its primvars:fire:fuelDensity:indices point past its values)")


def test_prim_translated_far_from_the_origin(tmp_path, capsys):
    p = _edit(_plane(tmp_path), lambda st: UsdGeom.Xformable(st.GetPrimAtPath("/World/Plane"))
              .AddTranslateOp().Set(Gf.Vec3d(3e7, 0, 0)))
    _check(capsys, p, "/World/Plane.xformOp:translate", "the prim sits 3e+07 m from the origin (over 1e+07 m)")


# -- fuels over time ---------------------------------------------------------------------
def test_deforming_mesh_burnt_as_a_volume(tmp_path, capsys):
    def fn(st):
        pts = UsdGeom.Mesh(st.GetPrimAtPath("/World/Ball")).GetPointsAttr()
        rest = pts.Get()
        pts.Set(rest, 1.0)
        pts.Set(Vt.Vec3fArray([Gf.Vec3f(p) * 1.2 for p in rest]), 4.0)
        st.GetPrimAtPath("/World/Ball").GetAttribute("fire:fuel:voxelSize").Set(0.05)
    p = _edit(_sphere(tmp_path), fn)
    _check(capsys, p, "/World/Ball.fire:fuel:voxelSize", "a deforming mesh cannot be burnt as a volume "
           "(voxel fuels move only rigidly, with their transform); set it to 0 to burn its surface")


def test_mesh_whose_point_count_changes(tmp_path, capsys):
    def fn(st):
        pts = UsdGeom.Mesh(st.GetPrimAtPath("/World/Plane")).GetPointsAttr()
        grid = list(pts.Get())
        pts.Set(Vt.Vec3fArray(grid), 1.0)
        pts.Set(Vt.Vec3fArray(grid + [Gf.Vec3f(2, 0, 2)]), 3.0)
    p = _edit(_plane(tmp_path), fn)
    _check(capsys, p, "/World/Plane.points", "has 26 points at frame 3 but 25 at the start (1); a fuel's "
           "topology must stay fixed over the run")
