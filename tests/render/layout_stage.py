"""A composed layout shaped like a published set: one prop asset (its own layer,
a subdivision cage), referenced hundreds of times as ``instanceable`` copies
on a grid, one copy de-instanced in the shot layer and burning
(``primvars:fire:ignitionTime`` on its mesh and flames above it). Plain pxr; used by
the layout tests and ``bench/bench_layout.py``."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, Vt

import demo_stages as ds


def write_prop(path: Path, subdiv: int = 3) -> Path:
    """A rock-like prop: an icosphere cage (20·4^subdiv triangles, catmullClark)."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdiv, radius=0.4)
    rng = np.random.default_rng(0)
    P = np.asarray(m.vertices) * (1.0 + 0.08 * rng.standard_normal((len(m.vertices), 1))) + [0, 0.4, 0]
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    root = UsdGeom.Xform.Define(st, "/Prop")
    st.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(st, "/Prop/Geom")
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(P.astype(np.float32)))
    mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray([3] * len(m.faces)))
    mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray(np.asarray(m.faces).ravel().tolist()))
    mesh.CreateDisplayColorAttr().Set(Vt.Vec3fArray([Gf.Vec3f(0.45, 0.4, 0.35)]))
    st.GetRootLayer().Save()
    return path


def write_layout(folder: Path, n: int = 300, subdiv: int = 3, burning: int = 0,
                 instanceable: bool = True) -> Path:
    """``folder/layout.usda``: ``n`` referenced copies of the prop on a grid (1.2 apart),
    copy ``burning`` de-instanced with ignition times and two flames; returns its path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    prop = write_prop(folder / "prop.usda", subdiv)
    path = folder / "layout.usda"
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    st.SetTimeCodesPerSecond(24.0)
    st.SetStartTimeCode(1); st.SetEndTimeCode(1)
    world = UsdGeom.Xform.Define(st, "/World")
    st.SetDefaultPrim(world.GetPrim())
    side = int(np.ceil(np.sqrt(n)))
    for i in range(n):
        x, z = (i % side - side / 2) * 1.2, -(i // side) * 1.2
        p = UsdGeom.Xform.Define(st, f"/World/Props/Prop_{i:04d}")
        p.GetPrim().GetReferences().AddReference(str(prop.name))
        p.AddTranslateOp().Set(Gf.Vec3d(x, 0, z))
        p.AddRotateYOp().Set(float(37 * i % 360))
        p.GetPrim().SetInstanceable(instanceable and i != burning)
    s = side * 0.8
    ds.add_mesh(st, "/World/Ground", [[-s, 0, -2 * s], [s, 0, -2 * s], [s, 0, 2], [-s, 0, 2]], [[0, 3, 2, 1]],
                color=(0.3, 0.3, 0.3))
    # the burning copy: ignition times on its (de-instanced) mesh, flames above it
    b = st.GetPrimAtPath(f"/World/Props/Prop_{burning:04d}/Geom")
    nv = len(UsdGeom.Mesh(b).GetPointsAttr().Get())
    pv = UsdGeom.PrimvarsAPI(b).CreatePrimvar("fire:ignitionTime", Sdf.ValueTypeNames.FloatArray,
                                              UsdGeom.Tokens.vertex)
    pv.Set(Vt.FloatArray(np.linspace(-40.0, 40.0, nv).astype(np.float32).tolist()))
    bx, bz = (burning % side - side / 2) * 1.2, -(burning // side) * 1.2
    ds.add_flames(st, [ds.flame_skeleton([bx + dx, 0.75, bz], 0.35, seed=k) for k, dx in enumerate((-0.1, 0.1))],
                  [0.12, 0.12])
    sun = UsdLux.DistantLight.Define(st, "/World/Sun")
    sun.CreateIntensityAttr(1.0)
    sun.CreateNormalizeAttr(True)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50, 30, 0))
    UsdLux.DomeLight.Define(st, "/World/Sky").CreateIntensityAttr(0.05)
    ds.add_camera(st, eye=(bx, 3.0, bz + 6.0), target=(bx, 0.4, bz - 3.0), focal=24.0)
    st.GetRootLayer().Save()
    return path
