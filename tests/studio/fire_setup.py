"""The fire setup the studio-asset tests put over ``tests/assets/studio/set.usda``.

Authored the way the README tells users to: :func:`usdfire.stage.author.new_fire_layer`
makes a layer over the asset (units, axis, time range copied), then the
authoring API puts fuel on the King's and the Queen's ``Geom/Render`` meshes
(both leaves are called ``Render``), one ignition on each, a camera and a
light. Lengths are centimetres (the asset's unit), the fire settings are in
the schema's SI units.
"""
from __future__ import annotations

from pathlib import Path

from pxr import Gf, Sdf, UsdGeom, UsdLux

import usdfire  # noqa: F401
from usdfire.stage.author import add_ignition, add_simulation, apply_fuel, new_fire_layer

ASSET_DIR = Path(__file__).resolve().parents[1] / "assets" / "studio"
ASSET = ASSET_DIR / "set.usda"
FUELS = ("/Set/King/Geom/Render", "/Set/Queen/Geom/Render")
PAWN_FUEL = "/Set/PawnA/Geom/Render"


def asset_bytes() -> dict[str, bytes]:
    """{relative path: content} of every file of the asset (to prove it is untouched)."""
    return {str(p.relative_to(ASSET_DIR)): p.read_bytes()
            for p in sorted(ASSET_DIR.rglob("*")) if p.is_file() and "__pycache__" not in p.parts}


def make_fire_layer(path: Path, *, frames: int = 36, pawn: bool = False, with_metadata: bool = True):
    """Write the fire layer ``path`` over the studio asset and return ``path``.

    ``pawn``: also list the fuel inside the instanceable ``PawnA`` in ``fire:fuels``
    and author its FireFuelAPI (hidden by instancing unless deinstanced).
    ``with_metadata=False`` makes the layer the README's old way (a bare sublayer,
    no metersPerUnit/upAxis), which ``check`` must refuse.
    """
    stage = new_fire_layer(path, over=ASSET)
    if not with_metadata:
        root = stage.GetRootLayer()
        for key in ("metersPerUnit", "upAxis"):
            root.pseudoRoot.ClearInfo(key)
    points = {FUELS[0]: (-4.0, -2.7, 1.2), FUELS[1]: (4.0, -2.2, 1.0)}
    for fuel, seed in points.items():
        apply_fuel(stage.GetPrimAtPath(fuel), density=1.0, burn_duration=0.8)
        add_ignition(stage, f"/Set/Fire/Ignite{fuel.split('/')[2]}", target=fuel, points=[seed])
    fuels = list(FUELS)
    if pawn:
        # below an instance root USD refuses stage edits and ignores layer opinions: write the
        # spec into the layer directly, as a DCC exporter or a text editor would
        spec = Sdf.CreatePrimInLayer(stage.GetRootLayer(), PAWN_FUEL)
        spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["FireFuelAPI"]))
        density = Sdf.AttributeSpec(spec, "fire:fuel:density", Sdf.ValueTypeNames.Float)
        density.default = 1.0
        fuels.append(PAWN_FUEL)
    add_simulation(stage, "/Set/Fire", fuels=fuels, spread_speed=0.05, flames_peak_length=0.035,
                   flames_density=30000, flames_lifetime=0.5, seed=3, start_time=1, end_time=frames)
    cam = UsdGeom.Camera.Define(stage, "/Set/Camera")
    cam.GetFocalLengthAttr().Set(35.0)
    cam.GetHorizontalApertureAttr().Set(36.0)
    cam.GetVerticalApertureAttr().Set(24.0)
    cam.GetClippingRangeAttr().Set(Gf.Vec2f(1.0, 1000.0))
    look = Gf.Matrix4d().SetLookAt(Gf.Vec3d(0, -30, 14), Gf.Vec3d(0, 0, 4), Gf.Vec3d(0, 0, 1))
    UsdGeom.Xformable(cam).AddTransformOp().Set(look.GetInverse())
    key = UsdLux.DistantLight.Define(stage, "/Set/Key")
    key.CreateIntensityAttr(1.2)
    key.CreateNormalizeAttr(True)      # UsdLux: irradiance = intensity
    UsdGeom.Xformable(key).AddRotateXYZOp().Set(Gf.Vec3f(50, 0, 30))
    UsdLux.DomeLight.Define(stage, "/Set/Sky").CreateIntensityAttr(0.08)
    stage.GetRootLayer().Save()
    return path
