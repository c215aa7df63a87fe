"""Small in-memory USD stages for render tests, benchmarks and example images
(test fixtures: not part of the installed package).

Built with pxr only (no simulator): a candle (one flame) and a burning sphere
(a sphere mesh with ``primvars:fire:ignitionTime`` and synthetic skeletons).
Y up, metres, 24 fps.
"""
from __future__ import annotations

import numpy as np

import usdfire  # noqa: F401  (registers the usdFire schema before any stage exists)
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, Vt


def _stage() -> Usd.Stage:
    st = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    st.SetTimeCodesPerSecond(24.0)
    st.SetStartTimeCode(1); st.SetEndTimeCode(1)
    w = UsdGeom.Xform.Define(st, "/World")
    st.SetDefaultPrim(w.GetPrim())
    return st


def add_camera(st, eye, target, focal=35.0, h_ap=36.0, v_ap=24.0, path="/World/Camera"):
    """A UsdGeom.Camera at ``eye`` looking at ``target`` (Y up)."""
    cam = UsdGeom.Camera.Define(st, path)
    cam.GetFocalLengthAttr().Set(float(focal))
    cam.GetHorizontalApertureAttr().Set(float(h_ap))
    cam.GetVerticalApertureAttr().Set(float(v_ap))
    cam.GetClippingRangeAttr().Set(Gf.Vec2f(0.01, 1000.0))
    m = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*eye), Gf.Vec3d(*target), Gf.Vec3d(0, 1, 0)).GetInverse()
    UsdGeom.Xformable(cam).AddTransformOp().Set(m)
    return cam


def add_mesh(st, path, points, faces, color=(0.5, 0.5, 0.5)):
    m = UsdGeom.Mesh.Define(st, path)
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.asarray(points, np.float32)))
    f = np.asarray(faces)
    m.GetFaceVertexCountsAttr().Set(Vt.IntArray([f.shape[1]] * len(f)))
    m.GetFaceVertexIndicesAttr().Set(Vt.IntArray(f.ravel().tolist()))
    m.CreateDisplayColorAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*color)]))
    m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)   # polygons as drawn, not a subdivision cage
    return m


def add_flames(st, skeletons: list[np.ndarray], widths, path="/World/Fire", look: dict | None = None):
    """A FireSimulation prim with a ``Flames`` BasisCurves child (time code 1)."""
    sim = st.DefinePrim(path, "FireSimulation")
    for k, v in (look or {}).items():
        typ = {"isovalue": Sdf.ValueTypeNames.Float, "intensity": Sdf.ValueTypeNames.Float,
               "layerThresholds": Sdf.ValueTypeNames.FloatArray,
               "layerColors": Sdf.ValueTypeNames.Color3fArray}[k]
        sim.CreateAttribute(f"fire:look:{k}", typ).Set(v)
    bc = UsdGeom.BasisCurves.Define(st, path + "/Flames")
    bc.GetTypeAttr().Set(UsdGeom.Tokens.linear)
    bc.GetWrapAttr().Set(UsdGeom.Tokens.nonperiodic)
    pts = np.concatenate(skeletons).astype(np.float32)
    bc.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts), 1.0)
    bc.GetCurveVertexCountsAttr().Set(Vt.IntArray([len(s) for s in skeletons]), 1.0)
    bc.GetWidthsAttr().Set(Vt.FloatArray([float(w) for w in widths]), 1.0)
    bc.SetWidthsInterpolation(UsdGeom.Tokens.uniform)
    pv = UsdGeom.PrimvarsAPI(bc.GetPrim())
    pv.CreatePrimvar("fire:age", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.uniform).Set(
        Vt.FloatArray([0.5] * len(skeletons)), 1.0)
    pv.CreatePrimvar("fire:detached", Sdf.ValueTypeNames.BoolArray, UsdGeom.Tokens.uniform).Set(
        Vt.BoolArray([False] * len(skeletons)), 1.0)
    return sim


def _cylinder(radius, y0, y1, n=32):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(a), np.zeros(n), radius * np.sin(a)], 1)
    bot = ring + [0, y0, 0]; top = ring + [0, y1, 0]
    pts = np.concatenate([bot, top, [[0, y1, 0]]])
    i = np.arange(n); j = (i + 1) % n
    side = np.concatenate([np.stack([i, n + i, n + j], 1), np.stack([i, n + j, j], 1)])
    cap = np.stack([n + i, np.full(n, 2 * n), n + j], 1)
    return pts, np.concatenate([side, cap])


def flame_skeleton(root, length, n=8, lean=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), wiggle=0.0, seed=0):
    """A curved skeleton of ``n`` segments from ``root``: up, bending by ``lean``."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0, 1, n + 1)[:, None]
    side = rng.normal(size=3) * wiggle * length
    p = (np.asarray(root) + u * length * np.asarray(up) + (u ** 2) * np.asarray(lean) * length
         + np.sin(np.pi * u) * side)
    return p


def candle_stage() -> Usd.Stage:
    """A 2 cm-wide candle with one 6 cm flame, a table top, a dim key light."""
    st = _stage()
    pts, f = _cylinder(0.02, 0.0, 0.12)
    add_mesh(st, "/World/Candle", pts, f, color=(0.85, 0.8, 0.7))
    add_mesh(st, "/World/Table", [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], [[0, 3, 2, 1]],
             color=(0.35, 0.25, 0.18))
    dl = UsdLux.DistantLight.Define(st, "/World/Key")
    dl.GetIntensityAttr().Set(0.15)
    dl.GetNormalizeAttr().Set(True)            # UsdLux: irradiance = intensity (nits · sr)
    UsdGeom.Xformable(dl).AddRotateXYZOp().Set(Gf.Vec3f(-50, 30, 0))
    sk = flame_skeleton([0, 0.125, 0], 0.06, lean=(0.08, 0, 0.0))
    add_flames(st, [sk], [0.018])
    add_camera(st, eye=(0.0, 0.16, 0.42), target=(0.0, 0.12, 0.0), focal=50.0)
    return st


def _icosphere(radius, subdiv=3):
    import trimesh
    m = trimesh.creation.icosphere(subdivisions=subdiv, radius=radius)
    return np.asarray(m.vertices), np.asarray(m.faces)


def burning_sphere_stage(n_flames: int = 60, seed: int = 1, time_code: float = 1.0,
                         flame_length: float = 0.35) -> Usd.Stage:
    """A unit-radius sphere on a floor, burning on its upper side (ignition from
    the top pole, ``primvars:fire:ignitionTime``), with ``n_flames`` skeletons."""
    st = _stage()
    P, F = _icosphere(1.0, 3)
    P = P + [0, 1.0, 0]
    m = add_mesh(st, "/World/Ball", P, F, color=(0.55, 0.42, 0.3))
    # ignition time (time codes): reached from the top pole at 20 codes per unit of arc
    ang = np.arccos(np.clip(P[:, 1] - 1.0, -1, 1))
    ig = ang * 20.0 - 20.0                      # the top already burnt long ago
    ig[ang > 1.6] = np.inf
    pv = UsdGeom.PrimvarsAPI(m.GetPrim()).CreatePrimvar(
        "fire:ignitionTime", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
    pv.Set(Vt.FloatArray(ig.astype(np.float32).tolist()))
    m.GetPrim().CreateAttribute("fire:fuel:burnDuration", Sdf.ValueTypeNames.Float).Set(0.5)
    add_mesh(st, "/World/Floor", [[-4, 0, -4], [4, 0, -4], [4, 0, 4], [-4, 0, 4]], [[0, 3, 2, 1]],
             color=(0.4, 0.4, 0.42))
    dl = UsdLux.DistantLight.Define(st, "/World/Key")
    dl.GetIntensityAttr().Set(0.25)
    dl.GetNormalizeAttr().Set(True)            # UsdLux: irradiance = intensity (nits · sr)
    UsdGeom.Xformable(dl).AddRotateXYZOp().Set(Gf.Vec3f(-45, -30, 0))
    dome = UsdLux.DomeLight.Define(st, "/World/Sky")
    dome.GetIntensityAttr().Set(0.03)
    rng = np.random.default_rng(seed)
    # roots on the burning band (angles 0.2 .. 1.45 rad from the top)
    th = np.arccos(rng.uniform(np.cos(1.45), np.cos(0.05), n_flames))
    ph = rng.uniform(0, 2 * np.pi, n_flames)
    nrm = np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], 1)
    sks, ws = [], []
    for k in range(n_flames):
        L = flame_length * rng.uniform(0.6, 1.2)
        up = nrm[k] * 0.3 + np.array([0, 1.0, 0]) * 0.7
        up /= np.linalg.norm(up)
        lean = np.array([0.0, 0.3, 0.0]) - 0.3 * nrm[k] * 0.0
        sks.append(flame_skeleton(nrm[k] + [0, 1, 0], L, lean=lean, up=up, wiggle=0.15, seed=seed + k))
        ws.append(L * 0.45)
    add_flames(st, sks, ws)
    add_camera(st, eye=(0.0, 1.6, 4.6), target=(0.0, 1.1, 0.0), focal=35.0)
    return st
