"""Moving fuels composed with plain pxr, shaped like production assets.

* :func:`torch`: a cylinder (the torch) with its tip ignited, parented under an
  animated ``Carrier`` Xform (rotateY then translate: the torch is carried
  along a quarter arc of radius 1 m in one second), the FireSimulation in
  world space beside it;
* :func:`arm`: a UsdSkel asset -- SkelRoot, a two-joint Skeleton, a
  SkelAnimation bending the elbow 0 -> 90 degrees, a tube mesh bound with
  per-vertex joint indices and weights (smooth blend around the elbow);
* :func:`growing`: a sphere whose ``points`` are time-sampled, growing x1.5 and
  rising 0.5 m;
* :func:`nested`: an asset in metres referenced into a centimetre stage under a
  x100 ``Asset`` Xform, the fuel, its ignition and the FireSimulation all inside
  the asset (``animated=True``: the ancestor also translates and turns);
* :func:`changing_topology`: a plane whose ``faceVertexIndices`` change at frame 5;
* :func:`voxel_box`: a box burnt as a volume (``fire:fuel:voxelSize``) on an
  animated ``Cart`` Xform (translating 0.6 m; ``turn=True``: also turning 60
  degrees about Y), ignited on one face (``deform=True``: the box's ``points``
  are also time-sampled, which a volume fuel cannot follow).

Fire attributes are authored as raw properties (``ApplyAPI`` + attribute names),
the way a DCC exporter writes them.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

import usdfire  # noqa: F401  (registers the schema)


def _stage(path: Path, start=1, end=24, mpu=1.0, up="Y"):
    path.parent.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up)
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    stage.SetTimeCodesPerSecond(24)
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(end)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    return stage


def _mesh(stage, path, tm: trimesh.Trimesh):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(tm.vertices, np.float32)))
    mesh.CreateFaceVertexCountsAttr([3] * len(tm.faces))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(tm.faces.reshape(-1).tolist()))
    mesh.CreateSubdivisionSchemeAttr("none")
    return mesh


def _fuel(prim, density=1.0, burn=2.0):
    prim.ApplyAPI("FireFuelAPI")
    prim.GetAttribute("fire:fuel:density").Set(density)
    prim.GetAttribute("fire:fuel:burnDuration").Set(burn)


def _ignite(stage, path, target, points, time=None):
    prim = stage.DefinePrim(path, "FireIgnition")
    prim.CreateRelationship("fire:target").SetTargets([Sdf.Path(target)])
    prim.GetAttribute("fire:points").Set(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points]))
    if time is not None:
        prim.GetAttribute("fire:time").Set(float(time))
    return prim


def _sim(stage, path, fuels, start, end, **attrs):
    prim = stage.DefinePrim(path, "FireSimulation")
    prim.CreateRelationship("fire:fuels").SetTargets([Sdf.Path(f) for f in fuels])
    prim.GetAttribute("fire:startTime").Set(float(start))
    prim.GetAttribute("fire:endTime").Set(float(end))
    for k, v in attrs.items():
        prim.GetAttribute(k).Set(v)
    return prim


def _lights(stage):
    """A key light and a dim sky, so the fuel shows beside its flames."""
    from pxr import UsdLux

    key = UsdLux.DistantLight.Define(stage, "/World/Key")
    key.CreateIntensityAttr(1.5)
    UsdGeom.Xformable(key).AddRotateXYZOp().Set(Gf.Vec3f(-45, 30, 0))
    UsdLux.DomeLight.Define(stage, "/World/Sky").CreateIntensityAttr(0.15)


def _camera(stage, path, eye, target, up=(0, 1, 0)):
    cam = UsdGeom.Camera.Define(stage, path)
    cam.GetFocalLengthAttr().Set(30.0)
    cam.GetHorizontalApertureAttr().Set(36.0)
    cam.GetVerticalApertureAttr().Set(24.0)
    cam.GetClippingRangeAttr().Set(Gf.Vec2f(0.01, 1000.0))
    look = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*eye), Gf.Vec3d(*target), Gf.Vec3d(*up))
    UsdGeom.Xformable(cam).AddTransformOp().Set(look.GetInverse())


def torch(path: Path, start: float = 1, frames: int = 24, sections: int = 24) -> Path:
    """The carried torch (see the module doc); the carrier turns 90 degrees over ``frames``."""
    end = start + frames - 1
    stage = _stage(path, start, end)
    UsdGeom.Xform.Define(stage, "/World")
    carrier = UsdGeom.Xform.Define(stage, "/World/Carrier")
    rot = carrier.AddRotateYOp()
    for k in range(frames):
        rot.Set(90.0 * k / (frames - 1), start + k)
    carrier.AddTranslateOp().Set(Gf.Vec3d(1.0, 0.0, 0.0))
    tm = trimesh.creation.cylinder(radius=0.03, height=0.5, sections=sections)
    tm.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))
    tm = tm.subdivide().subdivide()
    mesh = _mesh(stage, "/World/Carrier/Torch", tm)
    _fuel(mesh.GetPrim(), burn=3.0)
    _ignite(stage, "/World/Carrier/Ignite", "/World/Carrier/Torch", [(0.0, 0.25, 0.0)])
    _sim(stage, "/World/Fire", ["/World/Carrier/Torch"], start, end,
         **{"fire:spread:speed": 0.05, "fire:flames:peakLength": 0.12, "fire:flames:density": 4000.0,
            "fire:flames:lifetime": 0.5, "fire:seed": 5})
    _camera(stage, "/World/Camera", (0.55, 1.5, 1.5), (0.5, 0.05, -0.45))
    _lights(stage)
    stage.GetRootLayer().Save()
    return path


def arm(path: Path, start: float = 1, frames: int = 24, edge: float = 0.1,
        skinned: bool = True, sections: int = 24) -> Path:
    """A skinned two-joint arm along +X (shoulder at 0, elbow at 1 m) bending 90 degrees up;
    ``edge``: target edge length of the tube mesh (m), ``sections`` around it; ``skinned=False``: the same mesh
    unbound (static, in the rest pose: the benchmark's baseline)."""
    end = start + frames - 1
    stage = _stage(path, start, end)
    UsdGeom.Xform.Define(stage, "/World")
    root = UsdSkel.Root.Define(stage, "/World/Arm")
    skel = UsdSkel.Skeleton.Define(stage, "/World/Arm/Skel")
    joints = ["shoulder", "shoulder/elbow"]
    skel.CreateJointsAttr(joints)
    bind = [Gf.Matrix4d(1), Gf.Matrix4d().SetTranslate(Gf.Vec3d(1, 0, 0))]   # world space
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1),
                                                    Gf.Matrix4d().SetTranslate(Gf.Vec3d(1, 0, 0))]))
    anim = UsdSkel.Animation.Define(stage, "/World/Arm/Skel/Bend")
    anim.CreateJointsAttr(joints)
    anim.CreateTranslationsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0), Gf.Vec3f(1, 0, 0)]))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * 2))
    rot = anim.CreateRotationsAttr()
    for k in range(frames):
        a = math.radians(90.0 * k / (frames - 1))
        q = Gf.Quatf(math.cos(a / 2), Gf.Vec3f(0, 0, math.sin(a / 2)))
        rot.Set(Vt.QuatfArray([Gf.Quatf(1, Gf.Vec3f(0, 0, 0)), q]), start + k)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    tm = trimesh.creation.cylinder(radius=0.08, height=2.0, sections=sections)
    tm.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    tm.apply_translation([1.0, 0.0, 0.0])
    tm = tm.subdivide_to_size(edge)
    mesh = _mesh(stage, "/World/Arm/Mesh", tm)
    x = np.asarray(tm.vertices)[:, 0]
    w_elbow = np.clip((x - 0.85) / 0.3, 0.0, 1.0)       # smooth blend 0.85..1.15 m
    if skinned:
        _bind(UsdSkel.BindingAPI.Apply(mesh.GetPrim()), skel, x, w_elbow)
    _fuel(mesh.GetPrim(), burn=3.0)
    _ignite(stage, "/World/Fire/Ignite", "/World/Arm/Mesh", [(1.6, 0.08, 0.0)])
    _sim(stage, "/World/Fire", ["/World/Arm/Mesh"], start, end,
         **{"fire:spread:speed": 0.25, "fire:flames:peakLength": 0.15, "fire:flames:density": 800.0,
            "fire:flames:lifetime": 0.5, "fire:seed": 2})
    _camera(stage, "/World/Camera", (1.0, 0.7, 3.2), (0.8, 0.45, 0.0))
    _lights(stage)
    root.GetPrim()          # (keep the SkelRoot referenced for readers)
    stage.GetRootLayer().Save()
    return path


def _bind(binding, skel, x, w_elbow):
    """Bind a mesh to the arm's skeleton: shoulder weight 1 - w, elbow weight w per vertex."""
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(False, 2).Set(Vt.IntArray([0, 1] * len(x)))
    binding.CreateJointWeightsPrimvar(False, 2).Set(
        Vt.FloatArray(np.c_[1.0 - w_elbow, w_elbow].astype(np.float32).ravel().tolist()))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))


def growing(path: Path, start: float = 1, frames: int = 24) -> Path:
    """A sphere whose time-sampled points grow x1.5 and rise 0.5 m (samples every 6 frames)."""
    end = start + frames - 1
    stage = _stage(path, start, end)
    UsdGeom.Xform.Define(stage, "/World")
    tm = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    mesh = _mesh(stage, "/World/Blob", tm)
    pts = mesh.GetPointsAttr()
    pts.Clear()
    for k in list(range(0, frames, 6)) + [frames - 1]:
        f = k / (frames - 1)
        p = np.asarray(tm.vertices) * (1.0 + 0.5 * f) + np.array([0.0, 0.5 * f, 0.0])
        pts.Set(Vt.Vec3fArray.FromNumpy(p.astype(np.float32)), start + k)
    _fuel(mesh.GetPrim())
    _ignite(stage, "/World/Fire/Ignite", "/World/Blob", [(0.0, -0.3, 0.0)])
    _sim(stage, "/World/Fire", ["/World/Blob"], start, end,
         **{"fire:spread:speed": 0.3, "fire:flames:peakLength": 0.1, "fire:flames:density": 600.0,
            "fire:flames:lifetime": 0.5})
    stage.GetRootLayer().Save()
    return path


def nested(path: Path, animated: bool = False, frames: int = 12) -> Path:
    """A metre asset (ball, ignition, FireSimulation) under a x100 ``Asset`` in a cm stage."""
    asset = _stage(path.with_name(path.stem + "_asset.usda"), 1, frames)
    UsdGeom.SetStageMetersPerUnit(asset, 1.0)
    geo = UsdGeom.Xform.Define(asset, "/Prop")
    asset.SetDefaultPrim(geo.GetPrim())
    tm = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    mesh = _mesh(asset, "/Prop/Geom/Ball", tm)
    UsdGeom.Xformable(mesh).AddTranslateOp().Set(Gf.Vec3d(0.0, 0.1, 0.0))
    _fuel(mesh.GetPrim())
    _ignite(asset, "/Prop/Fire/Ignite", "/Prop/Geom/Ball", [(0.0, 0.0, 0.1)])
    # speeds/lengths in the schema's SI units: the stage's cm convert them
    _sim(asset, "/Prop/Fire", ["/Prop/Geom/Ball"], 1, frames,
         **{"fire:spread:speed": 0.05, "fire:flames:peakLength": 0.05, "fire:flames:density": 20000.0,
            "fire:flames:lifetime": 0.5})
    asset.GetRootLayer().Save()
    stage = _stage(path, 1, frames, mpu=0.01)
    UsdGeom.Xform.Define(stage, "/World")
    prop = UsdGeom.Xform.Define(stage, "/World/Asset")
    prop.GetPrim().GetReferences().AddReference("./" + asset.GetRootLayer().GetDisplayName())
    if animated:
        tr = prop.AddTranslateOp()
        ry = prop.AddRotateYOp()
        for k in range(frames):
            tr.Set(Gf.Vec3d(60.0 * k / (frames - 1), 20.0 * k / (frames - 1), -50.0), 1 + k)
            ry.Set(60.0 * k / (frames - 1), 1 + k)
    prop.AddScaleOp().Set(Gf.Vec3f(100.0, 100.0, 100.0))
    stage.GetRootLayer().Save()
    return path


def changing_topology(path: Path, frames: int = 8, change_at: float = 5) -> Path:
    """A two-triangle plane whose faceVertexIndices are re-authored at frame ``change_at``."""
    stage = _stage(path, 1, frames)
    UsdGeom.Xform.Define(stage, "/World")
    mesh = UsdGeom.Mesh.Define(stage, "/World/Sheet")
    mesh.CreatePointsAttr([Gf.Vec3f(0, 0, 0), Gf.Vec3f(1, 0, 0), Gf.Vec3f(1, 0, 1), Gf.Vec3f(0, 0, 1)])
    mesh.CreateFaceVertexCountsAttr([3, 3])
    idx = mesh.CreateFaceVertexIndicesAttr()
    idx.Set(Vt.IntArray([0, 3, 2, 0, 2, 1]), 1)
    idx.Set(Vt.IntArray([0, 3, 1, 3, 2, 1]), change_at)
    _fuel(mesh.GetPrim())
    _ignite(stage, "/World/Fire/Ignite", "/World/Sheet", [(0.5, 0.0, 0.5)])
    _sim(stage, "/World/Fire", ["/World/Sheet"], 1, frames, **{"fire:spread:speed": 0.1})
    stage.GetRootLayer().Save()
    return path


def voxel_box(path: Path, frames: int = 6, turn: bool = False, deform: bool = False) -> Path:
    """The voxel box on its cart (see the module doc), 0.4 m across, voxels of 0.04 m."""
    start, end = 1, frames
    stage = _stage(path, start, end)
    cart = UsdGeom.Xform.Define(stage, "/World/Cart")
    move = cart.AddTranslateOp()
    spin = cart.AddRotateYOp() if turn else None
    for k in range(frames):
        move.Set(Gf.Vec3d(0.6 * k / (frames - 1), 0.2, 0.0), start + k)
        if spin is not None:
            spin.Set(60.0 * k / (frames - 1), start + k)
    mesh = _mesh(stage, "/World/Cart/Crate", trimesh.creation.box(extents=(0.4, 0.4, 0.4)))
    _fuel(mesh.GetPrim(), burn=4.0)
    mesh.GetPrim().GetAttribute("fire:fuel:voxelSize").Set(0.04)
    if deform:
        rest = np.asarray(mesh.GetPointsAttr().Get(), np.float32)
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(rest), start)
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(rest * 1.3), end)
    _ignite(stage, "/World/Cart/Ignite", "/World/Cart/Crate", [(0.2, 0.0, 0.0)])
    _sim(stage, "/World/Fire", ["/World/Cart/Crate"], start, end,
         **{"fire:spread:speed": 0.4, "fire:seed": 3})
    stage.GetRootLayer().Save()
    return path
