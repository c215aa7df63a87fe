"""USD test helpers: small stages and meshes (imported by the stage and end-to-end tests)."""
from __future__ import annotations

import numpy as np
from pxr import Gf, Usd, UsdGeom

import usdfire  # noqa: F401  (registers the schema before any stage is opened)


def make_grid_mesh(stage, path, n=4, size=1.0, quads=True):
    """An n×n grid in the XZ plane (y = 0): quads, or quads split into triangles."""
    xs = np.linspace(0, size, n + 1)
    pts = np.array([(x, 0.0, z) for z in xs for x in xs])
    counts, idx = [], []
    for j in range(n):
        for i in range(n):
            a, b = j * (n + 1) + i, j * (n + 1) + i + 1
            c, d = b + n + 1, a + n + 1
            if quads and (i + j) % 2 == 0:
                counts.append(4); idx += [a, d, c, b]
            else:
                counts += [3, 3]; idx += [a, d, c, a, c, b]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in pts])
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(idx)
    return mesh


def new_stage(path=None, meters_per_unit=1.0, up="Y", end=5, frames_per_second=None):
    """A stage (in memory, or a new file at ``path``) with upAxis, metersPerUnit, 24 time
    codes per second, frames 1..``end``, a ``/World`` Xform as default prim; with
    ``frames_per_second`` that metadata too."""
    stage = Usd.Stage.CreateNew(str(path)) if path else Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, up)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    stage.SetTimeCodesPerSecond(24)
    if frames_per_second is not None:
        stage.SetFramesPerSecond(frames_per_second)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(end)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    return stage


def add_trimesh(stage, path, tm, translate=(0.0, 0.0, 0.0)):
    """Define a triangle UsdGeom.Mesh from a trimesh.Trimesh, moved by ``translate``."""
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in tm.vertices])
    mesh.CreateFaceVertexCountsAttr([3] * len(tm.faces))
    mesh.CreateFaceVertexIndicesAttr(tm.faces.reshape(-1).tolist())
    mesh.AddTranslateOp().Set(Gf.Vec3d(*map(float, translate)))
    return mesh


def add_vdb_volume(stage, path, vdb_file, field="density"):
    """A UsdVol.Volume at ``path`` whose field ``field`` reads grid ``field`` of ``vdb_file``."""
    from pxr import Sdf, UsdVol

    vol = UsdVol.Volume.Define(stage, path)
    f = UsdVol.OpenVDBAsset.Define(stage, f"{path}/{field}")
    f.CreateFilePathAttr(Sdf.AssetPath(vdb_file))
    f.CreateFieldNameAttr(field)
    vol.CreateFieldRelationship(field, f.GetPath())
    return vol
