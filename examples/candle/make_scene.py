"""Builds the candle example: one flame on a wick, no spread, gentle turbulence.

    python examples/candle/make_scene.py      # writes asset.usda and scene.usda here

A candle is authored as a fire that does not spread (``fire:spread:speed = 0``):
the ignition's seed on the wick tip carries one flame for the whole shot
(``fire:fuel:burnDuration`` longer than the shot).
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


def cylinder(radius: float, height: float, n: int = 32):
    """A closed cylinder on y = 0..height: quads around, n-gons as caps."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(a), np.zeros(n), radius * np.sin(a)], axis=1)
    pts = np.vstack([ring, ring + [0, height, 0]])
    counts = [4] * n + [n, n]
    idx = []
    for j in range(n):
        k = (j + 1) % n
        idx += [j, n + j, n + k, k]
    idx += list(range(n))                      # bottom cap (faces down)
    idx += list(range(2 * n - 1, n - 1, -1))   # top cap (faces up)
    return pts, counts, idx


def _mesh(stage, path, pts, counts, idx, translate=(0, 0, 0)):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(pts.tolist())
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(idx)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr([tuple(pts.min(0)), tuple(pts.max(0))])
    mesh.AddTranslateOp().Set(Gf.Vec3d(*translate))
    return mesh


def make_asset(path: Path) -> None:
    stage = new_asset_stage(path, 1, 48)
    body = _mesh(stage, "/World/Candle", *cylinder(0.025, 0.12))
    bind(body.GetPrim(), material(stage, "/World/Looks/Wax", (0.9, 0.85, 0.75)))
    wick = _mesh(stage, "/World/Wick", *cylinder(0.0015, 0.012, 8), translate=(0, 0.12, 0))
    bind(wick.GetPrim(), material(stage, "/World/Looks/Wick", (0.05, 0.04, 0.03)))
    add_floor(stage, "/World/Table", 0.5, 0.0, "Y", (0.3, 0.2, 0.12))
    cam = add_camera(stage, (0, 0.16, 0.42), (0, 0.14, 0), (0, 1, 0), 50.0, 24.0, 24.0, clip=(0.01, 10))
    # a candle lights its surroundings with a small, bright flame: photographed 3 stops up
    # (UsdGeom.Camera exposure), the room's dome 3 stops down to keep the same background
    cam.CreateExposureAttr(3.0)
    sky = UsdLux.DomeLight.Define(stage, "/World/Sky")
    sky.CreateIntensityAttr(0.0025)
    stage.GetRootLayer().Save()


def make_scene(path: Path, asset: Path) -> None:
    layer, stage = fire_layer_over(path, asset)
    apply_fuel(stage.GetPrimAtPath("/World/Wick"), burn_duration=100.0)
    add_ignition(stage, "/World/Fire/Light", target="/World/Wick", points=[(0, 0.132, 0)], time=1)
    add_wind(stage, "/World/Fire/Draught", type="turbulence", speed=0.15, frequency=15.0)
    add_simulation(stage, "/World/Fire", seed=3, start_time=1, end_time=48, spread_speed=0.0,
                   flames_segments=12, flames_lifetime=0.5, flames_peak_length=0.05,
                   flames_detach_rate=0.0, look_intensity=1.0)
    layer.Save()


def main() -> None:
    build_example(HERE, make_asset, make_scene)


if __name__ == "__main__":
    main()
