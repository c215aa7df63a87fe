"""Solver outputs -> USD: writers round-trip, the output layer is clean and atomic."""
from __future__ import annotations

import hashlib

import numpy as np
import pytest
import pyopenvdb
from pxr import Sdf, Usd, UsdGeom, UsdVol

from usdfire.model import Grid, NEVER_IGNITED
from usdfire.stage.layers import OutputLayer
from usdfire.stage.read import open_stage, stage_info
from usdfire.stage.validate_usd import usd_validation_problems
from usdfire.stage.vdb import read_vdb, write_vdb
from usdfire.stage.write import UsdSink


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _write_sample_outputs(fire_stage, out_path):
    info = stage_info(open_stage(fire_stage))
    out = OutputLayer(out_path, fire_stage, info, {"seed": 0})
    sink = UsdSink(out, "/World/Fire")
    rng = np.random.default_rng(0)
    frames = {}
    for t, n_curves in ((1, 1), (2, 3), (3, 0)):
        counts = rng.integers(3, 7, n_curves)
        pts = rng.normal(size=(counts.sum(), 3))
        frames[t] = (pts, counts)
        sink.curves("Fronts/Plane", t, pts, counts, wrap="periodic")
        sink.curves("Flames", t, pts, counts, widths=np.full(counts.sum(), 0.02),
                    uniform_primvars={"fire:age": rng.random(n_curves),
                                      "fire:detached": np.arange(n_curves) % 2 == 1})
        sink.points("Particles", t, pts, widths=np.full(len(pts), 0.01),
                    primvars={"fire:temperature": np.full(len(pts), 1200.0)})
    dens = rng.random((6, 5, 4)).astype(np.float32)
    vel = rng.normal(size=(6, 5, 4, 3)).astype(np.float32)
    for t in (1, 2):
        sink.volume("Smoke", t, {"density": Grid(data=dens * t, voxel_size=0.1, origin=np.array([-0.25, 0.0, -0.2])),
                                 "vel": Grid(data=vel, voxel_size=0.1, origin=np.array([-0.25, 0.0, -0.2]))})
    arrival = np.linspace(0, 3, 25).astype(np.float32)
    arrival[-1] = NEVER_IGNITED
    sink.vertex_primvar("/World/Plane", "fire:ignitionTime", arrival)
    out.commit()
    return frames, dens, vel, arrival


def test_writers_round_trip_through_reopened_stage_and_openvdb(fire_stage, tmp_path):
    out_path = tmp_path / "out" / "fire.usda"
    frames, dens, vel, arrival = _write_sample_outputs(fire_stage, out_path)
    stage = Usd.Stage.Open(str(out_path))
    fronts = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Fire/Fronts/Plane"))
    assert fronts.GetTypeAttr().Get() == "linear" and fronts.GetWrapAttr().Get() == "periodic"
    for t, (pts, counts) in frames.items():
        assert list(fronts.GetCurveVertexCountsAttr().Get(t)) == counts.tolist()
        assert np.allclose(np.asarray(fronts.GetPointsAttr().Get(t)), pts, atol=1e-6)
    flames = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Fire/Flames"))
    assert flames.GetWrapAttr().Get() == "nonperiodic"
    pv = UsdGeom.PrimvarsAPI(flames).GetPrimvar("fire:age")
    assert pv.GetInterpolation() == "uniform" and len(pv.Get(2)) == 3
    assert list(UsdGeom.PrimvarsAPI(flames).GetPrimvar("fire:detached").Get(2)) == [False, True, False]
    # ignition time on an over of the input mesh, inf preserved
    plane = stage.GetPrimAtPath("/World/Plane")
    it = np.asarray(UsdGeom.PrimvarsAPI(plane).GetPrimvar("fire:ignitionTime").Get())
    assert np.allclose(it[:-1], arrival[:-1]) and np.isinf(it[-1])
    spec = Sdf.Layer.FindOrOpen(str(out_path)).GetPrimAtPath("/World/Plane")
    assert spec.specifier == Sdf.SpecifierOver
    # volume: fields, time-sampled relative file paths, grids and transforms through pyopenvdb
    vol = UsdVol.Volume(stage.GetPrimAtPath("/World/Fire/Smoke"))
    assert set(vol.GetFieldPaths()) == {"density", "vel"}
    field = UsdVol.OpenVDBAsset(stage.GetPrimAtPath(vol.GetFieldPath("density")))
    assert field.GetFieldClassAttr().Get() == "fogVolume"
    assert field.GetFilePathAttr().GetTimeSamples() == [1.0, 2.0]
    asset = field.GetFilePathAttr().Get(2)
    assert asset.path.startswith("./fire_vdb.") and asset.resolvedPath
    grids = read_vdb(asset.resolvedPath)
    assert np.allclose(grids["density"].data, dens * 2)
    # vel is the same in both frames: written once, its filePath sampled once
    vel_field = UsdVol.OpenVDBAsset(stage.GetPrimAtPath(vol.GetFieldPath("vel")))
    assert vel_field.GetFilePathAttr().GetTimeSamples() == [1.0]
    vel_asset = vel_field.GetFilePathAttr().Get(2)
    assert "vel" not in read_vdb(asset.resolvedPath)
    assert np.allclose(read_vdb(vel_asset.resolvedPath)["vel"].data, vel)
    g = pyopenvdb.read(asset.resolvedPath, "density")
    assert g.gridClass == pyopenvdb.GridClass.FOG_VOLUME
    assert g.transform.indexToWorld((2, 0, 0)) == pytest.approx((-0.05, 0.0, -0.2))
    assert g.transform.voxelSize()[0] == pytest.approx(0.1)
    assert isinstance(pyopenvdb.read(vel_asset.resolvedPath, "vel"), pyopenvdb.Vec3SGrid)


def test_output_layer_clean_metadata_provenance_and_input_untouched(fire_stage, tmp_path):
    before = _sha(fire_stage)
    out_path = tmp_path / "fire.usda"
    _write_sample_outputs(fire_stage, out_path)
    assert _sha(fire_stage) == before
    layer = Sdf.Layer.FindOrOpen(str(out_path))
    assert list(layer.subLayerPaths) == ["./scene.usda"]
    assert "usdfire" in layer.comment and "seed: 0" in layer.comment
    assert layer.defaultPrim == "World" and layer.pseudoRoot.GetInfo("upAxis") == "Y"
    assert layer.pseudoRoot.GetInfo("metersPerUnit") == 1.0
    assert layer.pseudoRoot.GetInfo("timeCodesPerSecond") == 24
    # only the simulation's opinions: nothing under /World but Fire outputs and the mesh over
    world = layer.GetPrimAtPath("/World")
    assert world.specifier == Sdf.SpecifierOver
    assert set(world.nameChildren.keys()) == {"Fire", "Plane"}
    assert list(layer.GetPrimAtPath("/World/Plane").properties.keys()) == ["primvars:fire:ignitionTime"]
    fire = layer.GetPrimAtPath("/World/Fire")
    assert fire.specifier == Sdf.SpecifierOver and not fire.properties
    # the output layer alone and the composed stage both validate clean
    assert usd_validation_problems(Usd.Stage.Open(layer)) == []
    assert [p for p in (tmp_path).glob(".*")] == []          # no temporaries left


def test_failed_run_leaves_nothing(fire_stage, tmp_path):
    out_path = tmp_path / "fire.usda"
    info = stage_info(open_stage(fire_stage))
    with pytest.raises(RuntimeError):
        with OutputLayer(out_path, fire_stage, info) as out:
            sink = UsdSink(out)
            sink.volume("Smoke", 1, {"density": Grid(data=np.ones((2, 2, 2), np.float32), voxel_size=1.0,
                                                     origin=np.zeros(3))})
            raise RuntimeError("solver blew up")
    assert list(tmp_path.iterdir()) == [fire_stage]


def test_rerun_replaces_previous_output_atomically(fire_stage, tmp_path):
    out_path = tmp_path / "fire.usda"
    _write_sample_outputs(fire_stage, out_path)
    (first_dir,) = tmp_path.glob("fire_vdb.*")
    first = sorted(p.name for p in first_dir.iterdir())
    _write_sample_outputs(fire_stage, out_path)
    (second_dir,) = tmp_path.glob("fire_vdb.*")      # the previous run's folder is gone
    assert sorted(p.name for p in second_dir.iterdir()) == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fire.usda", second_dir.name, "scene.usda"]


def test_output_refuses_to_overwrite_input(fire_stage):
    with pytest.raises(ValueError, match="overwrite the input"):
        OutputLayer(fire_stage, fire_stage, stage_info(open_stage(fire_stage)))


def test_vdb_background_value_round_trips(tmp_path):
    t = np.full((5, 4, 3), 293.0, np.float32); t[2, 1, 1] = 1500.0
    write_vdb(tmp_path / "t.vdb", {"temperature": Grid(data=t, voxel_size=0.5, origin=np.zeros(3),
                                                       metadata={"background": 293.0})})
    g = pyopenvdb.read(str(tmp_path / "t.vdb"), "temperature")
    # stored as a field over the background value (fog volume, background 0), offset in metadata
    assert g.background == 0.0 and g.activeVoxelCount() == 1
    assert g["value_offset"] == pytest.approx(293.0)
    back = read_vdb(tmp_path / "t.vdb")["temperature"]
    assert np.array_equal(back.data, t) and back.metadata["background"] == pytest.approx(293.0)


def test_vdb_non_finite_and_bad_shape_rejected(tmp_path):
    bad = np.ones((2, 2, 2), np.float32); bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        write_vdb(tmp_path / "a.vdb", {"density": Grid(data=bad, voxel_size=1.0, origin=np.zeros(3))})
    with pytest.raises(ValueError, match="expected"):
        write_vdb(tmp_path / "a.vdb", {"density": Grid(data=np.ones((2, 2)), voxel_size=1.0, origin=np.zeros(3))})
