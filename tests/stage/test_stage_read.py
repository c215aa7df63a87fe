"""Stage -> solver inputs: meshes, primvars, ignitions, winds, settings and units."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from pxr import Gf, Sdf, UsdGeom

from usd_helpers import add_trimesh, make_grid_mesh, new_stage
from usdfire.stage.author import add_ignition, add_simulation, add_wind, apply_fuel
from usdfire.fields.triangulate import triangulate
from usdfire.fields.wind import user_wind
from usdfire.stage.read import read, read_look, read_mesh
from usdfire.stage.problems import StageError


def _transform(mesh):
    x = UsdGeom.Xformable(mesh)
    x.AddTranslateOp().Set(Gf.Vec3d(1.0, 2.0, -3.0))
    x.AddRotateXYZOp().Set(Gf.Vec3f(30.0, 45.0, 10.0))
    x.AddScaleOp().Set(Gf.Vec3f(2.0, 0.5, 1.5))


def test_transformed_partly_quad_mesh_matches_trimesh():
    stage = new_stage()
    parent = UsdGeom.Xform.Define(stage, "/World/Parent")
    parent.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 5.0))
    mesh = make_grid_mesh(stage, "/World/Parent/Plane", n=5)
    _transform(mesh)
    apply_fuel(mesh.GetPrim())
    fuel = read_mesh(mesh.GetPrim())

    # independent route: trimesh triangulates the polygons and applies the USD world matrix
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    pts = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64)
    polys, start = [], 0
    for c in counts:
        polys.append(idx[start:start + c]); start += c
    tris = trimesh.geometry.triangulate_quads([p for p in polys])
    ref = trimesh.Trimesh(pts, tris, process=False)
    world = np.array(UsdGeom.Xformable(mesh).ComputeLocalToWorldTransform(0)).T
    ref.apply_transform(world)

    ours = trimesh.Trimesh(fuel.points, fuel.faces, process=False)
    assert np.allclose(fuel.points, ref.vertices, atol=1e-6)
    assert ours.area == pytest.approx(ref.area, rel=1e-9)
    assert len(fuel.faces) == len(ref.faces) == sum(c - 2 for c in counts)
    # same orientation: normals agree triangle by triangle (sorted by centroid)
    key = lambda m: np.lexsort(np.round(m.triangles_center, 6).T)  # noqa: E731
    assert np.allclose(ours.face_normals[key(ours)], ref.face_normals[key(ref)], atol=1e-6)


def test_fan_triangulation_of_pentagon():
    tris = triangulate([5], [10, 11, 12, 13, 14])
    assert tris.tolist() == [[10, 11, 12], [10, 12, 13], [10, 13, 14]]


def test_vertex_primvars_and_constant_fallback():
    stage = new_stage()
    mesh = make_grid_mesh(stage, "/World/Plane", n=2)
    n = len(mesh.GetPointsAttr().Get())
    apply_fuel(mesh.GetPrim(), density=0.7, oxygen=0.4, vertex_density=np.linspace(0, 1, n))
    fuel = read_mesh(mesh.GetPrim())
    assert np.allclose(fuel.density, np.linspace(0, 1, n), atol=1e-6)
    assert np.allclose(fuel.oxygen, 0.4)


def test_ignition_projected_onto_sphere_surface():
    stage = new_stage()
    tm = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    mesh = add_trimesh(stage, "/World/Ball", tm, translate=(0, 3, 0))
    apply_fuel(mesh.GetPrim())
    add_ignition(stage, "/World/Ign", target="/World/Ball", points=[(0, 0, 5), (0.1, -0.2, 0.3)],
                 translate=(0, 3, 0))
    add_simulation(stage, "/World/Fire")
    inputs = read(stage)
    ig = inputs.ignitions[0]
    moved = trimesh.Trimesh(inputs.fuels[0].points, inputs.fuels[0].faces, process=False)
    _, dist, _ = trimesh.proximity.closest_point(moved, ig.surface_points)
    assert np.all(dist < 1e-9)
    r = np.linalg.norm(ig.surface_points - [0, 3, 0], axis=1)
    assert np.all(np.abs(r - 2.0) < 2.0 * (1 - np.cos(np.pi / 20)))   # within tessellation sag
    assert ig.surface_points[0] == pytest.approx([0, 3, 2], abs=0.1)
    assert ig.time == 0.0   # unauthored fire:time = the simulation start = 0 s on its clock


def test_units_converted_cm_z_up():
    stage = new_stage(meters_per_unit=0.01, up="Z")
    mesh = make_grid_mesh(stage, "/World/Plane", n=2)
    apply_fuel(mesh.GetPrim())
    add_wind(stage, "/World/Wind", type="uniform", direction=(0, 2, 0), speed={1: 1.0, 25: 3.0},
             frequency=2.0)
    add_simulation(stage, "/World/Fire", spread_speed=0.05, flames_density=200,
                   flames_peak_length=0.2, fluid_viscosity=1e-4)
    inputs = read(stage)
    s = inputs.settings
    assert s.spread_speed == pytest.approx(5.0)            # 0.05 m/s = 5 cm/s
    assert s.flames_density == pytest.approx(200 * 1e-4)   # per m² -> per cm²
    assert s.flames_peak_length == pytest.approx(20.0)
    assert s.fluid_viscosity == pytest.approx(1.0)         # 1e-4 m²/s = 1 cm²/s
    assert inputs.gravity == pytest.approx([0, 0, -981.0])
    w = inputs.winds[0]
    assert w.direction == pytest.approx([0, 1, 0])
    assert w.frequency == pytest.approx(0.02)              # 2 /m = 0.02 /cm
    # b_i(t) from time samples, seconds since the start (code 1), cm/s; linear in between, held outside
    assert w.strength(0.0) == pytest.approx(100.0)
    assert w.strength(12 / 24) == pytest.approx(200.0)
    assert w.strength(10.0) == pytest.approx(300.0)
    v = user_wind(inputs.winds, np.array([[0.0, 0, 0], [5, 5, 5]]), 12 / 24)
    assert v == pytest.approx(np.array([[0, 200.0, 0], [0, 200.0, 0]]))


def test_frame_clock_and_defaults_from_stage(fire_stage):
    inputs = read(fire_stage)
    assert inputs.clock.codes.tolist() == [1, 2, 3, 4, 5]
    assert inputs.clock.seconds.tolist() == [0, 1 / 24, 2 / 24, 3 / 24, 4 / 24]   # since the start
    assert inputs.settings.flames_segments == 8 and inputs.settings.seed == 0
    assert inputs.settings.look.layer_thresholds.tolist() == [16, 8, 4]


def test_read_look_fallbacks_order_and_untyped_prims():
    stage = new_stage()
    sim = add_simulation(stage, "/World/Fire")
    for lk in (read_look(None), read_look(sim), read_look(stage.DefinePrim("/World/Plain"))):
        assert lk.isovalue == 4 and lk.intensity == 1 and lk.exposure == 0
        assert lk.layer_thresholds.tolist() == [16, 8, 4]
        np.testing.assert_allclose(lk.layer_colors, [[1, 0.88, 0.42], [1, 0.5, 0.1], [0.75, 0.14, 0.02]],
                                   rtol=1e-6)
    # thresholds without colours: sorted innermost first, fallback colours cut to fit
    plain = stage.DefinePrim("/World/Plain")
    plain.CreateAttribute("fire:look:layerThresholds", Sdf.ValueTypeNames.FloatArray).Set([2.0, 9.0])
    lk = read_look(plain)
    assert lk.layer_thresholds.tolist() == [9, 2]
    np.testing.assert_allclose(lk.layer_colors, [[1, 0.88, 0.42], [1, 0.5, 0.1]], rtol=1e-6)
    sim.CreateAttribute("fire:look:intensity", Sdf.ValueTypeNames.Float).Set(-2.0)
    with pytest.raises(ValueError, match=r"/World/Fire.*intensity.*-2"):
        read_look(sim)


def test_relationship_selects_participants():
    stage = new_stage()
    a = make_grid_mesh(stage, "/World/A", n=2)
    b = make_grid_mesh(stage, "/World/B", n=2)
    apply_fuel(a.GetPrim()); apply_fuel(b.GetPrim())
    add_simulation(stage, "/World/Fire", fuels=["/World/B"])
    assert [f.path for f in read(stage).fuels] == ["/World/B"]


def test_mesh_with_voxel_size_is_burnt_as_a_fractional_volume():
    # fire:fuel:voxelSize > 0 turns a closed mesh fuel into a voxel fuel whose
    # density ramps across the surface (trimesh voxels 4x finer, averaged)
    stage = new_stage()
    ball = add_trimesh(stage, "/World/Ball", trimesh.creation.icosphere(subdivisions=3, radius=0.3))
    apply_fuel(ball.GetPrim(), voxel_size=0.05)
    add_simulation(stage, fuels=[ball.GetPath()])
    inp = read(stage)
    assert not inp.fuels and len(inp.volumes) == 1
    vol = inp.volumes[0]
    d = vol.density
    assert vol.path == "/World/Ball" and vol.isovalue == 0.5
    assert np.any((d > 0.05) & (d < 0.95))                    # a ramp, not a 0/1 staircase
    # the occupied volume is the ball's (icosphere: 0.1116 m^3) within 1 %
    h = vol.index_to_world[0, 0]
    assert d.sum() * h ** 3 == pytest.approx(trimesh.creation.icosphere(3, 0.3).volume, rel=0.01)
    # voxels around the isovalue sit on the sphere
    idx = np.argwhere((d > 0.35) & (d < 0.65))
    x = idx @ vol.index_to_world[:3, :3].T + vol.index_to_world[:3, 3]
    assert np.abs(np.linalg.norm(x, axis=1) - 0.3).max() < 0.5 * h


def test_open_mesh_with_voxel_size_names_prim_and_attribute():
    stage = new_stage()
    plane = make_grid_mesh(stage, "/World/Sheet", n=3)
    apply_fuel(plane.GetPrim(), voxel_size=0.1)
    add_simulation(stage, fuels=[plane.GetPath()])
    with pytest.raises(StageError, match=r"/World/Sheet.*fire:fuel:voxelSize.*0\.1.*not watertight"):
        read(stage)
