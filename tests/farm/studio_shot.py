"""A small shot shaped like a studio's: the asset in its own file, referenced
into the shot from a sub-folder, centimetres and Z up, the mesh named
``Render`` under ``geo``; fire authored as overs in the shot layer with the
authoring API. Frames 1..24 at 24 fps, a camera and a dome light, few flames (fast renders).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Usd, UsdGeom, UsdLux

import usdfire  # noqa: F401
from usdfire.stage.author import add_ignition, add_simulation, apply_fuel


def _stage(path: Path) -> Usd.Stage:
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(st, 0.01)
    st.SetTimeCodesPerSecond(24)
    st.SetFramesPerSecond(24)
    return st


def write_asset(path: Path, n: int = 12, size_cm: float = 100.0) -> Path:
    """A plank: /Asset/geo/Render, an n x n quad grid of ``size_cm`` in the XY plane."""
    path.parent.mkdir(parents=True, exist_ok=True)
    st = _stage(path)
    root = UsdGeom.Xform.Define(st, "/Asset")
    Usd.ModelAPI(root.GetPrim()).SetKind(Kind.Tokens.component)
    st.SetDefaultPrim(root.GetPrim())
    UsdGeom.Scope.Define(st, "/Asset/geo")
    xs = np.linspace(-size_cm / 2, size_cm / 2, n + 1)
    pts = [Gf.Vec3f(float(x), float(y), 0.0) for y in xs for x in xs]
    idx = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            idx += [a, a + 1, a + n + 2, a + n + 1]
    mesh = UsdGeom.Mesh.Define(st, "/Asset/geo/Render")
    mesh.CreatePointsAttr(pts)
    mesh.CreateFaceVertexCountsAttr([4] * (n * n))
    mesh.CreateFaceVertexIndicesAttr(idx)
    mesh.CreateDisplayColorAttr([Gf.Vec3f(0.55, 0.4, 0.25)])
    st.GetRootLayer().Save()
    return path


def write_shot(folder: Path, spread_speed: float = 0.5, frames: int = 24,
               flames_density: float = 30.0) -> Path:
    """``folder/shot.usda`` referencing ``folder/assets/plank/asset.usda``; returns the shot path.

    ``spread_speed`` in m/s; ``flames_density`` flames per m² (low: fast bakes).
    """
    folder = Path(folder)
    write_asset(folder / "assets" / "plank" / "asset.usda")
    shot = folder / "shot.usda"
    st = _stage(shot)
    st.SetStartTimeCode(1)
    st.SetEndTimeCode(frames)
    world = UsdGeom.Xform.Define(st, "/World")
    st.SetDefaultPrim(world.GetPrim())
    plank = st.DefinePrim("/World/Set/Plank")
    plank.GetReferences().AddReference("./assets/plank/asset.usda")
    render = st.GetPrimAtPath("/World/Set/Plank/geo/Render")
    apply_fuel(render, density=1.0, burn_duration=3.0)
    add_ignition(st, "/World/Fire/Ignite", target="/World/Set/Plank/geo/Render",
                 points=[(-30.0, -30.0, 0.0)])
    add_simulation(st, "/World/Fire", spread_speed=spread_speed, seed=3, end_time=frames,
                   flames_density=flames_density, flames_peak_length=0.15)
    cam = UsdGeom.Camera.Define(st, "/World/Cam")
    cam.GetFocalLengthAttr().Set(30.0)
    cam.GetHorizontalApertureAttr().Set(36.0)
    cam.GetVerticalApertureAttr().Set(20.25)
    cam.GetClippingRangeAttr().Set(Gf.Vec2f(1.0, 10000.0))
    m = Gf.Matrix4d().SetLookAt(Gf.Vec3d(0, -150, 120), Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 0, 1)).GetInverse()
    UsdGeom.Xformable(cam).AddTransformOp().Set(m)
    UsdLux.DomeLight.Define(st, "/World/Sky").GetIntensityAttr().Set(0.3)
    st.GetRootLayer().Save()
    return shot
