"""Builds the burning-sphere example with the authoring API.

    python examples/sphere/make_scene.py      # writes asset.usda and scene.usda here

``asset.usda`` stands for a studio's existing asset: a quad-dominant sphere on a
ground plane, a camera and lights, nothing about fire. ``scene.usda`` sublayers
it and adds only the fire setup: FireFuelAPI on the sphere (with a per-vertex
fuel-density override: a damp band that burns slowly), two ignition seeds, a
breeze and gentle turbulence, and the FireSimulation settings.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from pxr import Gf, UsdGeom, UsdLux

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from examples.common import (add_camera, add_floor, bind, build_example, fire_layer_over, material,  # noqa: E402
                             new_asset_stage)  # noqa: E402
from usdfire.stage.author import add_ignition, add_simulation, add_wind, apply_fuel  # noqa: E402

RADIUS = 0.5


def uv_sphere(radius: float, n_lon: int = 48, n_lat: int = 24):
    """Quads between latitude rings, triangle fans at the poles (like a DCC's UV sphere)."""
    lat = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    rings = np.stack([np.outer(np.sin(lat), np.cos(lon)), np.repeat(np.cos(lat)[:, None], n_lon, 1),
                      np.outer(np.sin(lat), np.sin(lon))], axis=-1).reshape(-1, 3)
    pts = np.vstack([[0, 1, 0], rings, [0, -1, 0]]) * radius
    top, bottom = 0, len(pts) - 1
    ring = lambda r, j: 1 + r * n_lon + (j % n_lon)  # noqa: E731
    counts, idx = [], []
    for j in range(n_lon):
        counts.append(3); idx += [top, ring(0, j + 1), ring(0, j)]
    for r in range(n_lat - 2):
        for j in range(n_lon):
            counts.append(4); idx += [ring(r, j), ring(r, j + 1), ring(r + 1, j + 1), ring(r + 1, j)]
    for j in range(n_lon):
        counts.append(3); idx += [bottom, ring(n_lat - 2, j), ring(n_lat - 2, j + 1)]
    return pts, counts, idx


def make_asset(path: Path) -> None:
    stage = new_asset_stage(path, 1, 96)

    pts, counts, idx = uv_sphere(RADIUS)
    sphere = UsdGeom.Mesh.Define(stage, "/World/Sphere")
    sphere.CreatePointsAttr(pts.tolist())
    sphere.CreateFaceVertexCountsAttr(counts)
    sphere.CreateFaceVertexIndicesAttr(idx)
    sphere.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    sphere.CreateExtentAttr([(-RADIUS,) * 3, (RADIUS,) * 3])
    sphere.AddTranslateOp().Set(Gf.Vec3d(0, RADIUS, 0))
    bind(sphere.GetPrim(), material(stage, "/World/Looks/Wood", (0.55, 0.36, 0.2)))

    add_floor(stage, "/World/Ground", 3.0, 0.0, "Y", (0.35, 0.35, 0.38))
    add_camera(stage, (0.0, 1.1, 3.4), (0, 0.65, 0), (0, 1, 0), 35.0, 36.0, 20.25)

    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateIntensityAttr(0.6)
    sun.CreateNormalizeAttr(True)      # UsdLux: the sun disc gives irradiance = intensity
    sun.CreateColorAttr(Gf.Vec3f(0.8, 0.85, 1.0))
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50, 30, 0))
    sky = UsdLux.DomeLight.Define(stage, "/World/Sky")
    sky.CreateIntensityAttr(0.05)
    sky.CreateColorAttr(Gf.Vec3f(0.4, 0.45, 0.6))
    stage.GetRootLayer().Save()


def make_scene(path: Path, asset: Path) -> None:
    layer, stage = fire_layer_over(path, asset)
    sphere = stage.GetPrimAtPath("/World/Sphere")
    pts = np.asarray(UsdGeom.Mesh(sphere).GetPointsAttr().Get())
    # a damp band around the equator on the far side (z < 0): fuel density 0.3
    damp = np.where((np.abs(pts[:, 1]) < 0.08) & (pts[:, 2] < 0), 0.3, 1.0)
    apply_fuel(sphere, density=1.0, oxygen=1.0, burn_duration=2.5, vertex_density=damp)
    add_ignition(stage, "/World/Fire/Ignition", target="/World/Sphere",
                 points=[(0.45, 0.25, 0.25), (-0.4, 0.3, -0.3)], time=1)
    add_wind(stage, "/World/Fire/Breeze", type="uniform", direction=(1, 0, 0),
             speed={1: 0.2, 96: 0.6})
    add_wind(stage, "/World/Fire/Gusts", type="turbulence", speed=0.35, frequency=2.0)
    add_simulation(stage, "/World/Fire", seed=7, start_time=1, end_time=96,
                   spread_speed=0.15, spread_wind_factor=1.0, spread_slope_factor=1.0,
                   flames_density=600, flames_segments=8, flames_lifetime=0.8,
                   flames_peak_length=0.22, flames_detach_rate=0.3)
    layer.Save()


def main() -> None:
    build_example(HERE, make_asset, make_scene)


if __name__ == "__main__":
    main()
