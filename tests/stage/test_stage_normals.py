"""Authored normals read for the renderer (usdfire.stage.normals), composed with plain pxr.

A cube of six quads with faceVarying ``primvars:normals`` (indexed: six normals,
24 indices), the same cube with ``normals`` per face (uniform) and per vertex;
every corner of the fan triangles gets the normal the interpolation says, and
the picture mesh keeps the cube's hard edges."""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import usdfire  # noqa: F401
from usdfire.stage.render_read import read_mesh

P = [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1), (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]
QUADS = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5), (0, 4, 7, 3)]
FACE_N = [(0, 0, -1), (0, 0, 1), (0, -1, 0), (0, 1, 0), (1, 0, 0), (-1, 0, 0)]


def _cube(stage, path):
    m = UsdGeom.Mesh.Define(stage, path)
    m.GetPointsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*p) for p in P]))
    m.GetFaceVertexCountsAttr().Set([4] * 6)
    m.GetFaceVertexIndicesAttr().Set([i for q in QUADS for i in q])
    m.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    return m


@pytest.mark.parametrize("how", ["facevarying_indexed", "uniform_attr"])
def test_cube_normals_per_corner(how):
    st = Usd.Stage.CreateInMemory()
    m = _cube(st, "/Cube")
    if how == "facevarying_indexed":
        pv = UsdGeom.PrimvarsAPI(m.GetPrim()).CreatePrimvar(
            "normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.faceVarying)
        pv.Set(Vt.Vec3fArray([Gf.Vec3f(*n) for n in FACE_N]))
        pv.SetIndices(Vt.IntArray([f for f in range(6) for _ in range(4)]))
    else:
        m.GetNormalsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*n) for n in FACE_N]))
        m.SetNormalsInterpolation(UsdGeom.Tokens.uniform)
    rec = read_mesh(m.GetPrim(), Usd.TimeCode.Default())
    assert rec.corner_normals is not None and rec.corner_normals.shape == (12, 3, 3)
    want = np.repeat(np.array(FACE_N, float)[np.repeat(np.arange(6), 2)][:, None, :], 3, axis=1)
    assert np.allclose(rec.corner_normals, want)

    from usdfire.render.picture_mesh import picture_mesh
    pm = picture_mesh(rec, 0.0, 24.0)
    assert len(pm.points) == 24                    # every corner of a vertex split: hard edges
    c = pm.points[pm.tris]
    f = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    for k in range(3):
        assert np.allclose(pm.normals[pm.tris[:, k]], f, atol=1e-6)


def test_vertex_normals_and_bad_count():
    st = Usd.Stage.CreateInMemory()
    m = _cube(st, "/Cube")
    vn = np.array(P, float) / np.sqrt(3.0)
    m.GetNormalsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*n) for n in vn]))
    m.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    rec = read_mesh(m.GetPrim(), Usd.TimeCode.Default())
    assert np.allclose(rec.corner_normals, vn[rec.tris])
    m.GetNormalsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(0, 0, 1)] * 3))
    with pytest.raises(ValueError, match=r"/Cube: normals has 3 values, vertex interpolation needs 8"):
        read_mesh(m.GetPrim(), Usd.TimeCode.Default())
