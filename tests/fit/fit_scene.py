"""A small flame scene for the fit tests, composed with plain pxr as a production
asset would be: a floor, a key light, a camera, and a FireSimulation prim whose
``Flames`` BasisCurves hold different skeletons at time codes 1 and 2 (so one
frame can be fitted and the other held out). Y up, metres, 24 fps."""
from __future__ import annotations

from pathlib import Path

import numpy as np

import usdfire  # noqa: F401  (registers the usdFire schema before any stage exists)
from usd_helpers import new_stage
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, Vt

#: the look a target is rendered with (intensity and all three layer colours changed)
TARGET_LOOK = {"fire:look:intensity": 1.6,
               "fire:look:layerColors": [(1.0, 0.95, 0.7), (0.9, 0.35, 0.12), (0.5, 0.08, 0.05)]}


def _skeletons(seed: int, n: int = 7):
    rng = np.random.default_rng(seed)
    out, widths = [], []
    for k in range(n):
        root = np.array([rng.uniform(-0.25, 0.25), 0.0, rng.uniform(-0.15, 0.15)])
        L = rng.uniform(0.25, 0.4)
        lean = rng.normal(size=3) * 0.06
        u = np.linspace(0.0, 1.0, 9)[:, None]
        out.append(root + u * np.array([0.0, L, 0.0]) + u ** 2 * lean * [1, 0, 1])
        widths.append(0.35 * L)
    return out, widths


def write_scene(path: str | Path) -> str:
    """Write the scene to ``path`` (.usda); returns the path."""
    st = new_stage(path, end=2)
    floor = UsdGeom.Mesh.Define(st, "/World/Floor")
    floor.GetPointsAttr().Set(Vt.Vec3fArray([(-2, 0, -2), (2, 0, -2), (2, 0, 2), (-2, 0, 2)]))
    floor.GetFaceVertexCountsAttr().Set([4])
    floor.GetFaceVertexIndicesAttr().Set([0, 3, 2, 1])
    floor.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    floor.CreateDisplayColorAttr().Set(Vt.Vec3fArray([(0.3, 0.28, 0.26)]))
    key = UsdLux.DistantLight.Define(st, "/World/Key")
    key.GetIntensityAttr().Set(0.2)
    UsdGeom.Xformable(key).AddRotateXYZOp().Set(Gf.Vec3f(-50, 20, 0))
    cam = UsdGeom.Camera.Define(st, "/World/Camera")
    cam.GetFocalLengthAttr().Set(35.0)
    cam.GetHorizontalApertureAttr().Set(36.0)
    cam.GetVerticalApertureAttr().Set(24.0)
    m = Gf.Matrix4d().SetLookAt(Gf.Vec3d(0, 0.3, 1.3), Gf.Vec3d(0, 0.18, 0), Gf.Vec3d(0, 1, 0)).GetInverse()
    UsdGeom.Xformable(cam).AddTransformOp().Set(m)
    st.DefinePrim("/World/Fire", "FireSimulation")
    bc = UsdGeom.BasisCurves.Define(st, "/World/Fire/Flames")
    bc.GetTypeAttr().Set(UsdGeom.Tokens.linear)
    bc.GetWrapAttr().Set(UsdGeom.Tokens.nonperiodic)
    bc.SetWidthsInterpolation(UsdGeom.Tokens.uniform)
    for t, seed in ((1.0, 11), (2.0, 23)):
        sk, w = _skeletons(seed)
        bc.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.concatenate(sk).astype(np.float32)), t)
        bc.GetCurveVertexCountsAttr().Set(Vt.IntArray([len(s) for s in sk]), t)
        bc.GetWidthsAttr().Set(Vt.FloatArray(w), t)
    st.GetRootLayer().Save()
    return str(path)


def write_look_layer(stage_path: str | Path, path: str | Path, look: dict = TARGET_LOOK) -> str:
    """A layer over ``stage_path`` with ``look`` on /World/Fire (how a TD authors a look)."""
    layer = Sdf.Layer.CreateNew(str(path))
    layer.subLayerPaths.append(str(Path(stage_path).resolve()))
    st = Usd.Stage.Open(layer)
    prim = st.OverridePrim("/World/Fire")
    prim.CreateAttribute("fire:look:intensity", Sdf.ValueTypeNames.Float).Set(float(look["fire:look:intensity"]))
    prim.CreateAttribute("fire:look:layerColors", Sdf.ValueTypeNames.Color3fArray).Set(
        Vt.Vec3fArray([Gf.Vec3f(*c) for c in look["fire:look:layerColors"]]))
    layer.Save()
    return str(path)
