"""Writes the studio-style test asset in this folder (run once; the files are committed).

Shaped like a published USD reference asset, not like what usdfire authors:

* ``set.usda``: the assembly (``kind = assembly``, ``defaultPrim = "Set"``,
  centimetres, Z up) of components brought in by ``references``: ``King`` and
  ``Queen`` (with a ``size`` variant selection), a ``Board`` and two
  ``instanceable`` ``Pawn`` s;
* ``components/<name>/<name>.usda``: each component (``kind = component``)
  holds its materials and a ``variantSets = "size"``, and ``payload`` s its
  geometry from ``<name>_geom.usda``, whose one mesh is ``Geom/Render`` in
  every component (so leaf names collide);
* King and Queen are ``catmullClark`` control cages (lathed profiles of a few
  hundred vertices); the King's material reads its colour from a
  ``UsdUVTexture`` (``wood.png``, ``st`` primvar), the Queen's is a constant
  ``UsdPreviewSurface``;
* the Board's material is a reference to a MaterialX file (``board.mtlx``),
  which usd-core cannot read: a composition error outside the fire setup;
* the Queen's and the Board's bindings are bare ``material:binding``
  relationships without ``MaterialBindingAPI`` (a shading finding of
  UsdValidation, on a fuel for the Queen).

No usdfire code is used: only ``pxr`` and Pillow.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Sdf, Usd, UsdGeom, UsdShade, Vt

HERE = Path(__file__).resolve().parent


def lathe(profile: list[tuple[float, float]], segments: int):
    """Closed surface of revolution about +Z: ``profile`` is (radius, z) from the bottom
    pole (radius 0) to the top pole (radius 0). Quads between rings, triangle fans at
    the poles; per-vertex ``st`` (u around, v up)."""
    rings = profile[1:-1]
    pts, st = [(0.0, 0.0, profile[0][1])], [(0.5, 0.0)]
    for j, (r, z) in enumerate(rings):
        for i in range(segments):
            a = 2 * math.pi * i / segments
            pts.append((r * math.cos(a), r * math.sin(a), z))
            st.append((i / segments, (j + 1) / (len(rings) + 1)))
    top = len(pts)
    pts.append((0.0, 0.0, profile[-1][1]))
    st.append((0.5, 1.0))
    counts, idx = [], []
    ring = lambda j, i: 1 + j * segments + (i % segments)  # noqa: E731
    for i in range(segments):
        counts.append(3); idx += [0, ring(0, i + 1), ring(0, i)]
    for j in range(len(rings) - 1):
        for i in range(segments):
            counts.append(4); idx += [ring(j, i), ring(j, i + 1), ring(j + 1, i + 1), ring(j + 1, i)]
    last = len(rings) - 1
    for i in range(segments):
        counts.append(3); idx += [top, ring(last, i), ring(last, i + 1)]
    return np.array(pts), counts, idx, np.array(st)


KING = [(0, 0), (2.6, 0), (2.7, 0.8), (2.2, 1.6), (1.5, 2.6), (1.1, 4.0), (0.9, 5.6), (1.2, 6.6),
        (1.9, 7.2), (1.4, 7.8), (1.0, 8.6), (1.3, 9.2), (0.6, 9.8), (0, 10.2)]
QUEEN = [(0, 0), (2.5, 0), (2.6, 0.7), (2.1, 1.5), (1.4, 2.5), (1.0, 3.8), (0.8, 5.2), (1.1, 6.2),
         (1.8, 6.8), (2.0, 7.6), (1.2, 8.2), (0.5, 8.8), (0, 9.0)]
PAWN = [(0, 0), (1.8, 0), (1.9, 0.6), (1.3, 1.2), (0.8, 2.2), (0.7, 3.0), (1.1, 3.6), (1.2, 4.3),
        (0.8, 5.0), (0, 5.2)]


def _metadata(stage: Usd.Stage, default: str) -> None:
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.LinearUnits.centimeters)
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(48)
    stage.SetDefaultPrim(stage.GetPrimAtPath(f"/{default}"))


def _bind(prim: Usd.Prim, material: str, api: bool) -> None:
    """Bind ``material``; ``api=False`` authors the bare ``material:binding`` relationship
    without applying ``MaterialBindingAPI``, as many published assets still do."""
    if api:
        UsdShade.MaterialBindingAPI.Apply(prim).GetDirectBindingRel().SetTargets([Sdf.Path(material)])
    else:
        prim.CreateRelationship("material:binding").SetTargets([Sdf.Path(material)])


def _geom_layer(name: str, profile, scheme: str, material: str, segments: int = 24,
                binding_api: bool = True) -> str:
    """``<name>_geom.usda``: the payload with ``/<name>/Geom/Render``."""
    file = f"{name.lower()}_geom.usda"
    stage = Usd.Stage.CreateNew(str(HERE / "components" / name.lower() / file))
    root = UsdGeom.Xform.Define(stage, f"/{name}")
    UsdGeom.Scope.Define(stage, f"/{name}/Geom")
    mesh = UsdGeom.Mesh.Define(stage, f"/{name}/Geom/Render")
    pts, counts, idx, st = lathe(profile, segments)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(idx)
    mesh.CreateSubdivisionSchemeAttr(scheme)
    lo, hi = pts.min(0), pts.max(0)
    mesh.CreateExtentAttr([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))])
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            UsdGeom.Tokens.vertex).Set(
        Vt.Vec2fArray.FromNumpy(st.astype(np.float32)))
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                            UsdGeom.Tokens.constant).Set([Gf.Vec3f(0.5, 0.4, 0.3)])
    _bind(mesh.GetPrim(), f"/{name}/Looks/{material}", binding_api)
    stage.SetDefaultPrim(root.GetPrim())
    _metadata(stage, name)
    stage.GetRootLayer().Save()
    return file


def _preview_material(stage: Usd.Stage, path: str, color=None, texture: str | None = None) -> None:
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    if texture:
        reader = UsdShade.Shader.Define(stage, f"{path}/StReader")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
        tex = UsdShade.Shader.Define(stage, f"{path}/Texture")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(texture))
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            reader.ConnectableAPI(), "result")
        rgb = tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
        shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(rgb)
    else:
        shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")


def component(name: str, profile, scheme: str, material: str, binding_api: bool = True, **look) -> str:
    """``components/<name>/<name>.usda``: kind component, materials, size variants,
    payload of the geometry."""
    folder = HERE / "components" / name.lower()
    folder.mkdir(parents=True, exist_ok=True)
    geom = _geom_layer(name, profile, scheme, material, binding_api=binding_api)
    file = f"{name.lower()}.usda"
    stage = Usd.Stage.CreateNew(str(folder / file))
    root = UsdGeom.Xform.Define(stage, f"/{name}").GetPrim()
    Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
    root.GetPayloads().AddPayload(f"./{geom}")
    UsdGeom.Scope.Define(stage, f"/{name}/Looks")
    _preview_material(stage, f"/{name}/Looks/{material}", **look)
    sizes = root.GetVariantSets().AddVariantSet("size")
    for size, scale in (("small", 0.8), ("large", 1.0)):
        sizes.AddVariant(size)
        sizes.SetVariantSelection(size)
        with sizes.GetVariantEditContext():
            geo = stage.OverridePrim(f"/{name}/Geom")
            UsdGeom.Xformable(geo).AddScaleOp().Set(Gf.Vec3f(scale, scale, scale))
    sizes.SetVariantSelection("large")
    stage.SetDefaultPrim(root)
    _metadata(stage, name)
    stage.GetRootLayer().Save()
    return f"./components/{name.lower()}/{file}"


def board() -> str:
    """The board: a flat square mesh whose material comes from ``board.mtlx``."""
    folder = HERE / "components" / "board"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "board.mtlx").write_text(
        '<?xml version="1.0"?>\n<materialx version="1.38">\n'
        '  <standard_surface name="SR_board" type="surfaceshader">\n'
        '    <input name="base_color" type="color3" value="0.2, 0.15, 0.1" />\n'
        '  </standard_surface>\n'
        '  <surfacematerial name="Board" type="material">\n'
        '    <input name="surfaceshader" type="surfaceshader" nodename="SR_board" />\n'
        '  </surfacematerial>\n</materialx>\n')
    stage = Usd.Stage.CreateNew(str(folder / "board.usda"))
    root = UsdGeom.Xform.Define(stage, "/Board").GetPrim()
    Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
    UsdGeom.Scope.Define(stage, "/Board/Geom")
    mesh = UsdGeom.Mesh.Define(stage, "/Board/Geom/Render")
    n, size = 8, 24.0
    xs = np.linspace(-size / 2, size / 2, n + 1)
    pts = np.array([(x, y, 0.0) for y in xs for x in xs], dtype=np.float32)
    counts, idx = [], []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            counts.append(4); idx += [a, a + 1, a + n + 2, a + n + 1]
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(idx)
    mesh.CreateSubdivisionSchemeAttr("none")
    mesh.CreateExtentAttr([Gf.Vec3f(*map(float, pts.min(0))), Gf.Vec3f(*map(float, pts.max(0)))])
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                            UsdGeom.Tokens.constant).Set([Gf.Vec3f(0.35, 0.3, 0.25)])
    UsdGeom.Scope.Define(stage, "/Board/Looks")
    mat = stage.DefinePrim("/Board/Looks/Board", "Material")
    mat.GetReferences().AddReference("./board.mtlx", "/MaterialX/Materials/Board")
    _bind(mesh.GetPrim(), "/Board/Looks/Board", api=False)
    stage.SetDefaultPrim(root)
    _metadata(stage, "Board")
    stage.GetRootLayer().Save()
    return "./components/board/board.usda"


def wood_texture() -> None:
    """``components/king/wood.png``: 64×64 warm stripes (a wood-like grain)."""
    from PIL import Image

    u, v = np.meshgrid(np.linspace(0, 1, 64), np.linspace(0, 1, 64))
    grain = 0.5 + 0.5 * np.sin(2 * math.pi * (6 * v + 0.6 * np.sin(2 * math.pi * 2 * u)))
    rgb = np.stack([0.55 + 0.3 * grain, 0.32 + 0.18 * grain, 0.12 + 0.08 * grain], axis=-1)
    Image.fromarray((rgb * 255).astype(np.uint8)).save(HERE / "components" / "king" / "wood.png")


def assembly(parts: dict[str, str]) -> None:
    stage = Usd.Stage.CreateNew(str(HERE / "set.usda"))
    root = UsdGeom.Xform.Define(stage, "/Set").GetPrim()
    Usd.ModelAPI(root).SetKind(Kind.Tokens.assembly)
    placements = {"King": ((-4.0, 0.0, 0.0), None), "Queen": ((4.0, 0.0, 0.0), "small"),
                  "Board": ((0.0, 0.0, 0.0), None), "PawnA": ((-6.0, 7.0, 0.0), None),
                  "PawnB": ((6.0, 7.0, 0.0), None)}
    for prim_name, (offset, size) in placements.items():
        comp = "Pawn" if prim_name.startswith("Pawn") else prim_name
        prim = UsdGeom.Xform.Define(stage, f"/Set/{prim_name}").GetPrim()
        prim.GetReferences().AddReference(parts[comp])
        UsdGeom.Xformable(prim).AddTranslateOp().Set(Gf.Vec3d(*offset))
        if size:
            prim.GetVariantSets().GetVariantSet("size").SetVariantSelection(size)
        if comp == "Pawn":
            prim.SetInstanceable(True)
    stage.SetDefaultPrim(root)
    _metadata(stage, "Set")
    stage.GetRootLayer().Save()


def main() -> None:
    for old in HERE.rglob("*.usda"):
        old.unlink()
    parts = {"King": component("King", KING, "catmullClark", "Wood", texture="./wood.png"),
             "Queen": component("Queen", QUEEN, "catmullClark", "Ivory", binding_api=False,
                                color=(0.85, 0.8, 0.7)),
             "Pawn": component("Pawn", PAWN, "none", "Ebony", color=(0.12, 0.1, 0.1)),
             "Board": board()}
    wood_texture()
    assembly(parts)


if __name__ == "__main__":
    main()
