"""Builds the burning-table example (Voxel on Fire): wood around a metal frame, as USD.

    python examples/table/make_scene.py      # writes wood.vdb, metal.vdb, asset.usda, scene.usda

``asset.usda`` holds two ``Volume`` prims whose density fields are OpenVDB
files (the grids of :func:`examples.table.table.table_grids`: 2 cm voxels, Z up,
metres), a floor, a camera and lights. ``scene.usda`` adds the fire: FireFuelAPI
on both volumes (the metal with ``fire:fuel:combustible = false``), two
ignition seeds, a 1 m/s breeze along +x and the simulation settings.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, UsdGeom, UsdLux, UsdVol

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from examples.common import add_camera, add_floor, build_example, fire_layer_over  # noqa: E402
from examples.table.table import SIZE, table_grids  # noqa: E402
from usdfire.model import Grid  # noqa: E402
from usdfire.stage.author import add_ignition, add_simulation, add_wind, apply_fuel  # noqa: E402
from usdfire.stage.vdb import write_vdb  # noqa: E402

FRAMES = 120


def _volume(stage, path, vdb_name, lo, hi):
    vol = UsdVol.Volume.Define(stage, path)
    field = UsdVol.OpenVDBAsset.Define(stage, f"{path}/density")
    field.CreateFilePathAttr(Sdf.AssetPath(f"./{vdb_name}"))
    field.CreateFieldNameAttr("density")
    field.CreateFieldClassAttr("fogVolume")
    field.CreateFieldDataTypeAttr("float")
    vol.CreateFieldRelationship("density", field.GetPath())
    vol.CreateExtentAttr([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))])
    return vol


def make_asset(path: Path) -> None:
    from examples.common import new_asset_stage

    wood, metal, m = table_grids()
    h, origin = float(m[0, 0]), m[:3, 3]
    for name, data in (("wood.vdb", wood), ("metal.vdb", metal)):
        write_vdb(HERE / name, {"density": Grid(data, h, origin)}, {"usdfire:example": "table"})
    lo = origin - 0.5 * h
    hi = lo + np.array(wood.shape) * h
    stage = new_asset_stage(path, 1, FRAMES)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.Xform.Define(stage, "/World/Table")
    _volume(stage, "/World/Table/Wood", "wood.vdb", lo, hi)
    _volume(stage, "/World/Table/Metal", "metal.vdb", lo, hi)
    add_floor(stage, "/World/Floor", 3.0, -0.04, "Z", (0.3, 0.3, 0.32))
    add_camera(stage, (-0.55, -1.35, 1.05), (SIZE[0] / 2, SIZE[1] / 2, 0.35), (0, 0, 1),
               30.0, 36.0, 24.0, clip=(0.05, 50))
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateIntensityAttr(0.5)
    sun.CreateNormalizeAttr(True)      # UsdLux: the sun disc gives irradiance = intensity
    sun.AddRotateXYZOp().Set(Gf.Vec3f(40, 0, 30))
    sky = UsdLux.DomeLight.Define(stage, "/World/Sky")
    sky.CreateIntensityAttr(0.05)
    stage.GetRootLayer().Save()


def make_scene(path: Path, asset: Path) -> None:
    layer, stage = fire_layer_over(path, asset)
    apply_fuel(stage.GetPrimAtPath("/World/Table/Wood"), density=1.0, burn_duration=1.2,
               density_field="density", isovalue=0.5)
    apply_fuel(stage.GetPrimAtPath("/World/Table/Metal"), combustible=False, isovalue=0.5)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Table/Wood",
                 points=[(0.1, 0.1, SIZE[2] + 0.05), (0.06, 0.06, 0.3)], time=2)
    add_wind(stage, "/World/Fire/Breeze", type="uniform", direction=(1, 0, 0), speed=1.0)
    add_simulation(stage, "/World/Fire", seed=7, start_time=1, end_time=FRAMES, spread_speed=0.25,
                   flames_lifetime=0.5)
    layer.Save()


def main() -> None:
    build_example(HERE, make_asset, make_scene)


if __name__ == "__main__":
    main()
