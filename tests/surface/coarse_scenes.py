"""Coarse production-like fuels composed with plain pxr (test fixtures).

* :func:`quad_scene` — a 2 m floor of two triangles (Y up, metres, 24 fps),
  FireFuelAPI on it, one ignition at its centre at time code 1, a camera
  looking straight down: no mesh vertex is within 1.4 m of the fire (drawn as
  authored, or as a subdivision surface with ``scheme=None``).
* :func:`van_scene` — a van-like box of 4.6 × 1.8 × 2 m made of six large
  quads, ignited on the roof.
"""
from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, Vt

import usdfire  # noqa: F401  (registers the schema before any stage exists)
from usd_helpers import new_stage

SPEED = 0.4           #: fire:spread:speed, m/s
DENSITY = 400.0       #: fire:flames:density, flames per m²
LIFETIME = 0.1        #: fire:flames:lifetime, s (short: the live count follows the area closely)


def _stage(path, end: int) -> Usd.Stage:
    return new_stage(path, end=end, frames_per_second=24.0)


def _mesh(st, path, points, counts, indices, color=(0.55, 0.5, 0.42), scheme="none"):
    m = UsdGeom.Mesh.Define(st, path)
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.asarray(points, np.float32)))
    m.GetFaceVertexCountsAttr().Set(Vt.IntArray(list(counts)))
    m.GetFaceVertexIndicesAttr().Set(Vt.IntArray(list(indices)))
    if scheme is not None:            # None: unauthored, USD's fallback catmullClark
        m.GetSubdivisionSchemeAttr().Set(scheme)
    m.CreateDisplayColorAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*color)]))
    prim = m.GetPrim()
    prim.ApplyAPI("FireFuelAPI")
    prim.CreateAttribute("fire:fuel:density", Sdf.ValueTypeNames.Float).Set(1.0)
    prim.CreateAttribute("fire:fuel:burnDuration", Sdf.ValueTypeNames.Float).Set(6.0)
    return m


def _fire(st, target, point, end: int):
    sim = st.DefinePrim("/World/Fire", "FireSimulation")
    for name, typ, val in (("fire:spread:speed", Sdf.ValueTypeNames.Float, SPEED),
                           ("fire:flames:density", Sdf.ValueTypeNames.Float, DENSITY),
                           ("fire:flames:lifetime", Sdf.ValueTypeNames.Float, LIFETIME),
                           ("fire:flames:peakLength", Sdf.ValueTypeNames.Float, 0.15),
                           ("fire:flames:detachRate", Sdf.ValueTypeNames.Float, 0.0),
                           ("fire:seed", Sdf.ValueTypeNames.Int, 3),
                           ("fire:startTime", Sdf.ValueTypeNames.Double, 1.0),
                           ("fire:endTime", Sdf.ValueTypeNames.Double, float(end))):
        sim.CreateAttribute(name, typ).Set(val)
    ig = st.DefinePrim("/World/Fire/Ignition", "FireIgnition")
    ig.CreateAttribute("fire:points", Sdf.ValueTypeNames.Point3fArray).Set(
        Vt.Vec3fArray([Gf.Vec3f(*map(float, point))]))
    ig.CreateRelationship("fire:target").SetTargets([Sdf.Path(target)])
    ig.CreateAttribute("fire:time", Sdf.ValueTypeNames.Double).Set(1.0)


def _light_and_camera(st, eye, target, up=(0, 0, -1)):
    cam = UsdGeom.Camera.Define(st, "/World/Camera")
    cam.GetFocalLengthAttr().Set(35.0)
    cam.GetHorizontalApertureAttr().Set(36.0)
    cam.GetVerticalApertureAttr().Set(36.0)
    cam.GetClippingRangeAttr().Set(Gf.Vec2f(0.01, 1000.0))
    m = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*eye), Gf.Vec3d(*target), Gf.Vec3d(*up)).GetInverse()
    UsdGeom.Xformable(cam).AddTransformOp().Set(m)
    UsdLux.DomeLight.Define(st, "/World/Sky").CreateIntensityAttr(1.0)


def quad_scene(path, end: int = 37, scheme="none"):
    """A 2 m two-triangle quad at y = 0 centred on the origin, ignited at its centre;
    ``scheme`` its subdivisionScheme (None: left unauthored, i.e. catmullClark)."""
    st = _stage(path, end)
    P = [(-1, 0, -1), (1, 0, -1), (1, 0, 1), (-1, 0, 1)]
    _mesh(st, "/World/Floor", P, [3, 3], [0, 3, 2, 0, 2, 1], scheme=scheme)
    _fire(st, "/World/Floor", (0.0, 0.0, 0.0), end)
    _light_and_camera(st, (0, 3.2, 0), (0, 0, 0))
    st.GetRootLayer().Save()
    return path


def van_scene(path, end: int = 25):
    """A 4.6 × 2 × 1.8 m box of six quads (outward wound), ignited on the roof."""
    st = _stage(path, end)
    x, y, z = 2.3, 2.0, 0.9
    P = [(-x, 0, -z), (x, 0, -z), (x, 0, z), (-x, 0, z),
         (-x, y, -z), (x, y, -z), (x, y, z), (-x, y, z)]
    quads = [(0, 1, 2, 3), (4, 7, 6, 5), (0, 4, 5, 1), (1, 5, 6, 2), (2, 6, 7, 3), (3, 7, 4, 0)]
    _mesh(st, "/World/Van", P, [4] * 6, [i for q in quads for i in q], color=(0.8, 0.8, 0.82))
    _fire(st, "/World/Van", (0.5, y, 0.1), end)
    _light_and_camera(st, (0.5, 6.0, 0.1), (0.5, y, 0.1))
    st.GetRootLayer().Save()
    return path
