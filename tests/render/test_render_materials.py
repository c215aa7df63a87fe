"""Materials and subdivision in the renderer's scene translation (render.materials,
render.subdivision): textures read through UsdUVTexture, one warning per
unreadable material, catmullClark cages refined."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt

import usdfire  # noqa: F401
from usdfire.render.materials import MaterialWarning, colors_of
from usdfire.stage.materials import read_surface_color


def surface_color(prim, time, nverts, face_vertex_indices=()):
    """What the renderer makes of a prim's material, as the stage reader hands it over."""
    sc = read_surface_color(prim, time, nverts, face_vertex_indices)
    return colors_of(sc, prim.GetStage().GetRootLayer().identifier)
from usdfire.render.subdivision import levels_for, refine


def _quad(stage, path, scheme="none", st=True):
    m = UsdGeom.Mesh.Define(stage, path)
    m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    m.CreateFaceVertexCountsAttr([4])
    m.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    m.CreateSubdivisionSchemeAttr(scheme)
    if st:
        UsdGeom.PrimvarsAPI(m).CreatePrimvar("uv", Sdf.ValueTypeNames.TexCoord2fArray,
                                             UsdGeom.Tokens.faceVarying).Set(
            Vt.Vec2fArray([(0, 0), (1, 0), (1, 1), (0, 1)]))
    return m


def _textured(stage, tmp_path, path="/Looks/Tex", file="tex.png"):
    from PIL import Image

    img = np.zeros((2, 2, 3), np.uint8)
    img[1, 0] = (255, 0, 0)      # bottom-left (st = (0, 0)) red
    img[0, 1] = (0, 0, 255)      # top-right (st = (1, 1)) blue
    Image.fromarray(img).save(tmp_path / "tex.png")
    mat = UsdShade.Material.Define(stage, path)
    surf = UsdShade.Shader.Define(stage, f"{path}/Surface")
    surf.CreateIdAttr("UsdPreviewSurface")
    reader = UsdShade.Shader.Define(stage, f"{path}/Reader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("uv")
    tex = UsdShade.Shader.Define(stage, f"{path}/Texture")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(f"./{file}"))
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("raw")
    tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3))
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    return mat


def test_texture_is_sampled_at_the_st_primvar(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "s.usda"))
    mesh = _quad(stage, "/M")
    mat = _textured(stage, tmp_path)
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    tex, st = surface_color(mesh.GetPrim(), Usd.TimeCode.Default(), 4, [0, 1, 2, 3])
    c = tex.sample(st)
    np.testing.assert_allclose(c[0], [1, 0, 0], atol=1e-6)     # st (0, 0): red texel
    np.testing.assert_allclose(c[2], [0, 0, 1], atol=1e-6)     # st (1, 1): blue texel
    np.testing.assert_allclose(c[1], [0, 0, 0], atol=1e-6)


def test_constant_diffuse_color(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    mesh = _quad(stage, "/M", st=False)
    mat = UsdShade.Material.Define(stage, "/Looks/C")
    surf = UsdShade.Shader.Define(stage, "/Looks/C/Surface")
    surf.CreateIdAttr("UsdPreviewSurface")
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.2, 0.4, 0.6))
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    c = surface_color(mesh.GetPrim(), Usd.TimeCode.Default(), 4)
    np.testing.assert_allclose(c, np.tile([0.2, 0.4, 0.6], (4, 1)), rtol=1e-6)


def test_one_warning_per_unreadable_material(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "w.usda"))
    mat = _textured(stage, tmp_path, "/Looks/Missing", file="nowhere.png")
    meshes = [_quad(stage, f"/M{i}") for i in range(3)]
    for m in meshes:
        UsdGeom.PrimvarsAPI(m).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                             UsdGeom.Tokens.constant).Set([Gf.Vec3f(0.1, 0.2, 0.3)])
        UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(mat)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _frame in range(2):
            for m in meshes:
                c = surface_color(m.GetPrim(), Usd.TimeCode.Default(), 4, [0, 1, 2, 3])
                np.testing.assert_allclose(c, np.tile([0.1, 0.2, 0.3], (4, 1)), rtol=1e-6)
    mine = [w for w in caught if issubclass(w.category, MaterialWarning)]
    assert len(mine) == 1 and "/Looks/Missing" in str(mine[0].message)
    assert "does not resolve" in str(mine[0].message)


def test_catmull_clark_cage_is_refined_and_values_follow():
    import trimesh

    cube = trimesh.creation.box()
    P, F = np.asarray(cube.vertices), np.asarray(cube.faces)
    assert levels_for(len(F), "catmullClark") == 2
    assert levels_for(len(F), "none") == 0 and levels_for(len(F), "bilinear") == 0
    values = P[:, 0].copy()                                    # a linear function of x
    P2, F2, attrs = refine(P, F, 2, {"x": values, "rgb": np.tile([0.2, 0.5, 0.9], (len(P), 1))})
    assert len(F2) == 16 * len(F)
    r = np.linalg.norm(P2, axis=1)
    assert r.max() < np.linalg.norm(P, axis=1).max()           # corners pulled in: smoothed
    assert attrs["x"].shape == (len(P2),) and attrs["rgb"].shape == (len(P2), 3)
    np.testing.assert_allclose(attrs["rgb"], np.tile([0.2, 0.5, 0.9], (len(P2), 1)), atol=1e-12)
    assert attrs["x"].min() >= values.min() - 1e-12 and attrs["x"].max() <= values.max() + 1e-12
    same = refine(P, F, 0, {"x": values})
    assert same[0] is not None and len(same[1]) == len(F)


def test_scene_draws_the_refined_surface(tmp_path):
    pytest.importorskip("mitsuba")
    from usdfire.render_stage import build_scene

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    cage = _quad(stage, "/Cage", scheme="catmullClark", st=False)
    flat = _quad(stage, "/Flat", scheme="none", st=False)
    UsdGeom.Xformable(flat).AddTranslateOp().Set(Gf.Vec3d(3, 0, 0))
    fs = build_scene(stage, 1.0, (16, 16))
    assert fs.scene_dict[fs.prim_keys["/Cage"]].vertex_count() > 4
    assert fs.scene_dict[fs.prim_keys["/Flat"]].vertex_count() == 4
    del cage


def test_a_cage_trimesh_cannot_refine_is_drawn_as_authored():
    from usdfire.render.subdivision import SubdivisionWarning, refine_cage

    # three triangles on one edge (0, 1): not a 2-manifold, one connected piece
    P = np.array([(0, 0, 0), (1, 0, 0), (0.5, 1, 0), (0.5, -1, 0), (0.5, 0, 1)], float)
    F = np.array([(0, 1, 2), (1, 0, 3), (0, 1, 4)])
    with pytest.warns(SubdivisionWarning, match="/Fan: subdivisionScheme 'catmullClark' not refined"):
        P2, F2, _ = refine_cage("/Fan", P, F, "catmullClark")
    assert len(P2) == 5 and len(F2) == 3


def test_a_display_color_primvar_reader_is_read_without_a_warning():
    """diffuseColor <- UsdPrimvarReader_float3(varname displayColor), the common DCC export:
    the prim's displayColor, exactly (no tolerance beyond float32 storage)."""
    stage = Usd.Stage.CreateInMemory()
    mesh = _quad(stage, "/M", st=False)
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                            UsdGeom.Tokens.constant).Set([Gf.Vec3f(0.7, 0.3, 0.1)])
    mat = UsdShade.Material.Define(stage, "/Looks/Dc")
    surf = UsdShade.Shader.Define(stage, "/Looks/Dc/Surface")
    surf.CreateIdAttr("UsdPreviewSurface")
    reader = UsdShade.Shader.Define(stage, "/Looks/Dc/Reader")
    reader.CreateIdAttr("UsdPrimvarReader_float3")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("displayColor")
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        reader.CreateOutput("result", Sdf.ValueTypeNames.Float3))
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        c = surface_color(mesh.GetPrim(), Usd.TimeCode.Default(), 4)
    assert not [w for w in caught if issubclass(w.category, MaterialWarning)]
    np.testing.assert_allclose(c, np.tile([0.7, 0.3, 0.1], (4, 1)), rtol=1e-6)
