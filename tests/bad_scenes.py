"""Three small valid scenes (a plane, a sphere with wind, a VDB volume) for the bad-input tests.

Each builder writes its files into a folder and returns the path of the stage to
run; the fire setup is a ``scene.usda`` over an ``asset.usda`` (as a studio
layers it), with the VDBs (fuel density, wind field) next to them. The reproducer
tests (``tests/stage/test_bad_input_cli.py``) and the fuzz suite
(``tests/fuzz/``) mutate them.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdVol

import usdfire  # noqa: F401
from usdfire.model import Grid
from usdfire.stage.author import add_ignition, add_simulation, add_wind, apply_fuel
from usdfire.stage.vdb import write_vdb
from usd_helpers import make_grid_mesh, new_stage


def _asset_and_scene(folder: Path, build_asset):
    folder.mkdir(parents=True, exist_ok=True)
    asset = new_stage(folder / "asset.usda")
    build_asset(asset)
    asset.GetRootLayer().Save()
    layer = Sdf.Layer.CreateNew(str(folder / "scene.usda"))
    layer.subLayerPaths.append("./asset.usda")
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(layer)
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(24)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(4)
    stage.SetDefaultPrim(stage.GetPrimAtPath("/World"))
    return stage


def plane_scene(folder: Path) -> Path:
    """A 4×4 grid fuel with one ignition; fronts and flames over 4 frames."""
    stage = _asset_and_scene(folder, lambda s: make_grid_mesh(s, "/World/Plane"))
    apply_fuel(stage.GetPrimAtPath("/World/Plane"), density=1.0)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Plane", points=[(0.5, 0.1, 0.5)])
    add_simulation(stage, "/World/Fire", spread_speed=0.1, end_time=4, flames_density=50.0)
    stage.GetRootLayer().Save()
    return folder / "scene.usda"


def _sphere(stage):
    import trimesh

    tm = trimesh.creation.icosphere(subdivisions=1, radius=0.3)
    mesh = UsdGeom.Mesh.Define(stage, "/World/Ball")
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in tm.vertices])
    mesh.CreateFaceVertexCountsAttr([3] * len(tm.faces))
    mesh.CreateFaceVertexIndicesAttr(tm.faces.reshape(-1).tolist())
    mesh.AddTranslateOp().Set(Gf.Vec3d(0, 0.3, 0))


def write_wind_vdb(path: Path) -> None:
    """A 6³ vec3 grid of 1 m/s along +x."""
    vel = np.zeros((6, 6, 6, 3), np.float32)
    vel[..., 0] = 1.0
    write_vdb(path, {"vel": Grid(data=vel, voxel_size=0.25, origin=np.full(3, -0.6))})


def sphere_scene(folder: Path) -> Path:
    """An icosphere fuel in a uniform breeze and a VDB wind field."""
    stage = _asset_and_scene(folder, _sphere)
    write_wind_vdb(folder / "wind.vdb")
    apply_fuel(stage.GetPrimAtPath("/World/Ball"), density=1.0, burn_duration=2.0)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Ball", points=[(0.3, 0.3, 0.0)])
    add_wind(stage, "/World/Fire/Breeze", type="uniform", direction=(1, 0, 0), speed={1: 0.2, 4: 0.5})
    add_wind(stage, "/World/Fire/Field", type="field", file="./wind.vdb", field_name="vel", speed=0.5)
    add_simulation(stage, "/World/Fire", spread_speed=0.15, end_time=4, flames_density=30.0, seed=3)
    stage.GetRootLayer().Save()
    return folder / "scene.usda"


def write_fuel_vdb(path: Path, n: int = 10, h: float = 0.04) -> None:
    """A ball of material density (fog volume), n³ voxels of size h."""
    x = (np.indices((n, n, n)).transpose(1, 2, 3, 0) - (n - 1) / 2) * h
    ball = np.clip(0.5 + (0.12 - np.linalg.norm(x, axis=-1)) / (2 * h), 0, 1).astype(np.float32)
    write_vdb(path, {"density": Grid(data=ball, voxel_size=h, origin=np.full(3, -(n - 1) / 2 * h))})


def _volume(stage):
    vol = UsdVol.Volume.Define(stage, "/World/Log")
    f = UsdVol.OpenVDBAsset.Define(stage, "/World/Log/density")
    f.CreateFilePathAttr(Sdf.AssetPath("./fuel.vdb"))
    f.CreateFieldNameAttr("density")
    vol.CreateFieldRelationship("density", f.GetPath())


def volume_scene(folder: Path) -> Path:
    """A VDB ball burnt by Voxel on Fire over 3 frames."""
    folder.mkdir(parents=True, exist_ok=True)
    write_fuel_vdb(folder / "fuel.vdb")
    stage = _asset_and_scene(folder, _volume)
    stage.SetEndTimeCode(3)
    apply_fuel(stage.GetPrimAtPath("/World/Log"), burn_duration=0.5)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Log", points=[(0.12, 0, 0)])
    add_simulation(stage, "/World/Fire", spread_speed=0.3, end_time=3)
    stage.GetRootLayer().Save()
    return folder / "scene.usda"


SCENES = {"plane": plane_scene, "sphere": sphere_scene, "volume": volume_scene}


def digests(folder: Path) -> dict[str, str]:
    """SHA-256 of every file under ``folder`` (to show inputs are never written)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}
