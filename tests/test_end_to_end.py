"""End to end through the CLI: a small stage simulated with every solver, then reopened.

Checks the contract of docs/outputs.md on real solver output: prim names and types,
time samples per frame, VDBs that pyopenvdb reads with the right grids and
transforms, the input untouched, and a clean UsdValidation.
"""
from __future__ import annotations

import hashlib

import usdfire  # noqa: F401  (first: registers the schema before pxr builds its registry)

import numpy as np
import pytest
import pyopenvdb
import trimesh
from pxr import Sdf, Usd, UsdGeom, UsdVol

from usd_helpers import add_trimesh, new_stage
from usdfire.cli import main
from usdfire.model import Grid
from usdfire.stage.author import add_ignition, add_simulation, add_wind, apply_fuel
from usdfire.stage.validate_usd import usd_validation_problems
from usdfire.stage.vdb import write_vdb


def _sphere_stage(path, fluid: bool):
    stage = new_stage(path)
    stage.SetEndTimeCode(12)
    tm = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    mesh = add_trimesh(stage, "/World/Ball", tm, translate=(0, 0.3, 0))
    apply_fuel(mesh.GetPrim(), burn_duration=2.0)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Ball", points=[(0.3, 0.3, 0)])
    add_wind(stage, "/World/Fire/Breeze", type="uniform", direction=(1, 0, 0), speed=0.3)
    add_simulation(stage, "/World/Fire", spread_speed=0.3, end_time=12, seed=1, flames_density=2000,
                   fluid_enabled=fluid, fluid_resolution=(16, 24, 16))
    stage.GetRootLayer().Save()
    return path


def _sha(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("e2e")
    scene = _sphere_stage(tmp / "scene.usda", fluid=True)
    before = _sha(scene)
    assert main(["simulate", str(scene), "-o", str(tmp / "out" / "fire.usda"), "-q"]) == 0
    return tmp, scene, before


def test_input_untouched_and_output_validates(simulated):
    tmp, scene, before = simulated
    assert _sha(scene) == before
    out = tmp / "out" / "fire.usda"
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == ["../scene.usda"]
    assert usd_validation_problems(Usd.Stage.Open(str(out))) == []
    assert usd_validation_problems(Usd.Stage.Open(layer)) == []  # the layer alone


def test_fronts_flames_and_ignition_time(simulated):
    tmp, _, _ = simulated
    stage = Usd.Stage.Open(str(tmp / "out" / "fire.usda"))
    fronts = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Fire/Fronts/World__Ball"))
    assert fronts.GetWrapAttr().Get() == "periodic"
    assert fronts.GetPointsAttr().GetTimeSamples() == list(range(1, 13))
    assert len(fronts.GetCurveVertexCountsAttr().Get(12)) >= 1
    flames = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Fire/Flames"))
    samples = flames.GetPointsAttr().GetTimeSamples()     # only frames that change are written
    assert samples[0] == 1 and samples[-1] == 12 and set(samples) <= set(range(1, 13))
    counts = np.asarray(flames.GetCurveVertexCountsAttr().Get(12))
    assert len(counts) > 0 and np.all(counts == 9)            # n = 8 segments, root first
    ages = UsdGeom.PrimvarsAPI(flames).GetPrimvar("fire:age").Get(12)
    assert len(ages) == len(counts) and min(ages) >= 0
    roots = np.asarray(flames.GetPointsAttr().Get(12))[np.cumsum(counts) - counts]
    assert np.allclose(np.linalg.norm(roots - [0, 0.3, 0], axis=1), 0.3, atol=0.01)
    it = np.asarray(UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/Ball"))
                    .GetPrimvar("fire:ignitionTime").Get())
    reached = np.isfinite(it)
    assert reached.any() and (~reached).any() and np.all(it[reached] >= 1.0)


def test_smoke_vdbs_read_back_with_grids_and_transform(simulated):
    tmp, _, _ = simulated
    stage = Usd.Stage.Open(str(tmp / "out" / "fire.usda"))
    vol = UsdVol.Volume(stage.GetPrimAtPath("/World/Fire/Smoke"))
    assert set(vol.GetFieldPaths()) == {"density", "temperature", "vel"}
    field = UsdVol.OpenVDBAsset(stage.GetPrimAtPath(vol.GetFieldPath("temperature")))
    samples = field.GetFilePathAttr().GetTimeSamples()    # a grid equal to the last is not rewritten
    assert samples[0] == 1 and samples[-1] == 12 and set(samples) <= set(range(1, 13))
    path = field.GetFilePathAttr().Get(12).resolvedPath
    grids, _ = pyopenvdb.readAll(path)
    by_name = {g.name: g for g in grids}
    assert set(by_name) == {"density", "temperature", "vel"}
    assert isinstance(by_name["vel"], pyopenvdb.Vec3SGrid)
    t = by_name["temperature"]
    assert t.gridClass == pyopenvdb.GridClass.FOG_VOLUME
    assert t.background == 0.0 and t["value_offset"] > 250   # K above the ambient, ambient in metadata
    h = t.transform.voxelSize()[0]
    dims = tuple(int(v) for v in t["usdfire:dims"].split("x"))
    temp = np.zeros(dims, np.float32)
    t.copyToArray(temp)
    hottest = np.array(t.transform.indexToWorld(tuple(int(v) for v in np.unravel_index(temp.argmax(), dims))))
    assert h > 0 and temp.max() > 20                # the flames heated the gas (K above ambient)
    assert hottest[1] > 0.0 and abs(hottest[0]) < 0.6 and abs(hottest[2]) < 0.6  # over the ball
    ext = np.asarray(vol.GetExtentAttr().Get(12))
    assert np.all(ext[0] <= [-0.3, 0.0, -0.3]) and np.all(ext[1] >= [0.3, 0.6, 0.3])


def test_voxel_fuel_end_to_end(tmp_path):
    stage = new_stage(tmp_path / "vox.usda")
    stage.SetEndTimeCode(4)
    n, h = 20, 0.02
    x = (np.indices((n, n, n)).transpose(1, 2, 3, 0) - (n - 1) / 2) * h
    ball = np.clip(0.5 + (0.15 - np.linalg.norm(x, axis=-1)) / (2 * h), 0, 1).astype(np.float32)
    origin = np.full(3, -(n - 1) / 2 * h)
    write_vdb(tmp_path / "ball.vdb", {"density": Grid(data=ball, voxel_size=h, origin=origin)})
    vol = UsdVol.Volume.Define(stage, "/World/Ball")
    f = UsdVol.OpenVDBAsset.Define(stage, "/World/Ball/density")
    f.CreateFilePathAttr(Sdf.AssetPath("./ball.vdb"))
    f.CreateFieldNameAttr("density")
    vol.CreateFieldRelationship("density", f.GetPath())
    apply_fuel(vol.GetPrim(), burn_duration=0.5)
    add_ignition(stage, "/World/Ign", target="/World/Ball", points=[(0.15, 0, 0)])
    add_simulation(stage, "/World/Fire", spread_speed=0.3, end_time=4)
    stage.GetRootLayer().Save()
    assert main(["simulate", str(tmp_path / "vox.usda"), "-o", str(tmp_path / "fire.usda"), "-q"]) == 0
    out = Usd.Stage.Open(str(tmp_path / "fire.usda"))
    burn = UsdVol.Volume(out.GetPrimAtPath("/World/Fire/Burn/World__Ball"))
    assert burn.GetPrim().GetRelationship("fire:source").GetTargets() == [Sdf.Path("/World/Ball")]
    asset = UsdVol.OpenVDBAsset(out.GetPrimAtPath(burn.GetFieldPath("density")))
    first = asset.GetFilePathAttr().Get(1).resolvedPath
    last = asset.GetFilePathAttr().Get(4).resolvedPath
    g0 = pyopenvdb.read(first, "density")
    g1 = pyopenvdb.read(last, "density")
    assert g0.transform.voxelSize()[0] == pytest.approx(h, rel=1e-6)
    a0 = np.zeros((40, 40, 40), np.float32); g0.copyToArray(a0)
    a1 = np.zeros((40, 40, 40), np.float32); g1.copyToArray(a1)
    assert a1.sum() < a0.sum()                              # material was consumed
    parts = UsdGeom.Points(out.GetPrimAtPath("/World/Fire/Particles"))
    assert parts.GetPointsAttr().GetTimeSamples()[-1] == 4
    assert usd_validation_problems(out) == []


def test_closed_mesh_burnt_as_volume_end_to_end(tmp_path):
    # fire:fuel:voxelSize > 0 on a Mesh: the CLI voxelizes it (fractional
    # occupancy) and writes Burn/<mesh> volumes that lose material
    stage = new_stage(tmp_path / "meshvox.usda")
    stage.SetEndTimeCode(4)
    ball = add_trimesh(stage, "/World/Log", trimesh.creation.icosphere(subdivisions=2, radius=0.15))
    apply_fuel(ball.GetPrim(), burn_duration=0.5, voxel_size=0.02)
    add_ignition(stage, "/World/Ign", target="/World/Log", points=[(0.15, 0, 0)])
    add_simulation(stage, "/World/Fire", spread_speed=0.3, end_time=4)
    stage.GetRootLayer().Save()
    assert main(["simulate", str(tmp_path / "meshvox.usda"), "-o", str(tmp_path / "fire.usda"),
                 "-q"]) == 0
    out = Usd.Stage.Open(str(tmp_path / "fire.usda"))
    burn = UsdVol.Volume(out.GetPrimAtPath("/World/Fire/Burn/World__Log"))
    asset = UsdVol.OpenVDBAsset(out.GetPrimAtPath(burn.GetFieldPath("density")))
    sums = []
    for code in (1, 4):
        g = pyopenvdb.read(asset.GetFilePathAttr().Get(code).resolvedPath, "density")
        a = np.zeros((40, 40, 40), np.float32)
        g.copyToArray(a, ijk=tuple(int(v) for v in g.evalActiveVoxelBoundingBox()[0]))
        sums.append(a.sum())
    # frame 1 holds the mesh's volume in voxels (measured 1708.7 against 1712),
    # frame 4 less (burning for 0.125 s)
    voxels = trimesh.creation.icosphere(subdivisions=2, radius=0.15).volume / 0.02 ** 3
    assert sums[0] == pytest.approx(voxels, rel=0.02) and sums[1] < sums[0]
    assert usd_validation_problems(out) == []
