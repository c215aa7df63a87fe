"""Helpers the example builders share: materials and the fire layer over an asset."""
from __future__ import annotations

import os
from pathlib import Path

import usdfire  # noqa: F401  (registers the schema before any stage is opened)
from pxr import Gf, Sdf, Usd, UsdShade

STAGE_METADATA = ("upAxis", "metersPerUnit", "timeCodesPerSecond", "framesPerSecond",
                  "startTimeCode", "endTimeCode", "defaultPrim")


def material(stage: Usd.Stage, path: str, color, roughness: float = 0.8) -> UsdShade.Material:
    """A UsdPreviewSurface material with a diffuse colour."""
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


def bind(prim: Usd.Prim, mat: UsdShade.Material) -> None:
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)


def fire_layer_over(path: Path, asset: Path) -> tuple[Sdf.Layer, Usd.Stage]:
    """A new layer at ``path`` that sublayers ``asset`` and copies its stage metadata;
    returns it with a stage whose edit target it is (the fire setup goes there)."""
    layer = Sdf.Layer.CreateNew(str(path))
    rel = os.path.relpath(asset, path.parent)
    layer.subLayerPaths.append(rel if rel.startswith(".") else f"./{rel}")
    asset_layer = Sdf.Layer.FindOrOpen(str(asset))
    for key in STAGE_METADATA:
        if asset_layer.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, asset_layer.pseudoRoot.GetInfo(key))
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(layer)
    return layer, stage


def new_asset_stage(path: Path, start: float, end: float, fps: float = 24.0,
                    meters_per_unit: float = 1.0) -> Usd.Stage:
    """A new Y-up asset stage with a /World default prim and the frame range set."""
    from pxr import UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(end)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    return stage


def build_example(here: Path, make_asset, make_scene) -> None:
    """Write ``asset.usda`` then ``scene.usda`` (the fire setup over it) in ``here``."""
    asset, scene = here / "asset.usda", here / "scene.usda"
    make_asset(asset)
    make_scene(scene, asset)
    print(f"wrote {asset} and {scene}")


def add_camera(stage: Usd.Stage, eye, target, up, focal: float, h_aperture: float,
               v_aperture: float, clip=(0.05, 100.0), path: str = "/World/Camera"):
    """A UsdGeom.Camera at ``eye`` looking at ``target`` (focal length and apertures in mm)."""
    from pxr import UsdGeom

    cam = UsdGeom.Camera.Define(stage, path)
    cam.CreateFocalLengthAttr(float(focal))
    cam.CreateHorizontalApertureAttr(float(h_aperture))
    cam.CreateVerticalApertureAttr(float(v_aperture))
    cam.CreateClippingRangeAttr(Gf.Vec2f(*map(float, clip)))
    view = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*eye), Gf.Vec3d(*target), Gf.Vec3d(*up))
    cam.AddTransformOp().Set(view.GetInverse())
    return cam


def add_floor(stage: Usd.Stage, path: str, half: float, height: float, up: str, color):
    """A square floor quad of side 2·half at ``height`` along the up axis ("Y" or "Z"), facing up."""
    from pxr import UsdGeom

    if up == "Y":
        pts = [(-half, height, -half), (half, height, -half), (half, height, half), (-half, height, half)]
        order = [0, 3, 2, 1]
    else:
        pts = [(-half, -half, height), (half, -half, height), (half, half, height), (-half, half, height)]
        order = [0, 1, 2, 3]
    floor = UsdGeom.Mesh.Define(stage, path)
    floor.CreatePointsAttr(pts)
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr(order)
    floor.CreateExtentAttr([pts[0], pts[2]])
    floor.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    bind(floor.GetPrim(), material(stage, f"/World/Looks/{floor.GetPrim().GetName()}", color))
    return floor
