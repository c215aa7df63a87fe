"""UsdLux lights → :class:`usdfire.render_model.LightData`, as the schema defines them.

Every value is read through its schema attribute, so an unauthored one is the
fallback the schema registry holds for that light type (a DistantLight's
``inputs:intensity`` is 50000, a SphereLight's ``radius`` 0.5, ...); nothing
here repeats those numbers.

Emission (UsdLux "Quantities and Units"): a light of ``intensity`` 1 and white
``color`` has a luminance of 1 nit, so the emitted radiance is

    L = intensity · 2^exposure · color · blackbody(colorTemperature) / sizeFactor

with blackbody(T) the rgb of ``UsdLux.BlackbodyTemperatureAsRgb`` (only when
``enableColorTemperature``) and sizeFactor = 1 unless ``normalize``, else the
world-space surface area of an area light (sphere 4πr², disk πr², rect w·h,
cylinder 2πrL, the transform's scale included) or, for a DistantLight with
θmax = angle/2, π sin²θmax (θmax ≤ π/2), (2 − sin²θmax) π (θmax > π/2), 1 at
θmax = 0. A ``treatAsPoint`` sphere keeps the sphere's power: a point light of
intensity L · π r² (its projected area).

What a light asks for that the renderer does not do is listed in
``LightData.unsupported`` (the renderer warns once per light): light and
shadow linking (a link collection that is not "everything"), ShapingAPI
(cone, focus, IES profile), light filters, portals, ShadowAPI changes,
``diffuse``/``specular`` multipliers other than 1, and the light types it does
not draw (PortalLight, GeometryLight, PluginLight, MeshLightAPI, VolumeLightAPI).
"""
from __future__ import annotations

import math

import numpy as np
from pxr import Usd, UsdLux

from usdfire.stage.query import world_matrix

#: light types that are read as a kind of LightData (UsdLux schema class → kind)
KINDS = ((UsdLux.DistantLight, "distant"), (UsdLux.SphereLight, "sphere"), (UsdLux.DiskLight, "disk"),
         (UsdLux.RectLight, "rect"), (UsdLux.CylinderLight, "cylinder"), (UsdLux.DomeLight, "dome"),
         (UsdLux.DomeLight_1, "dome"))
#: light prims the renderer cannot draw (read only to be named in a warning)
UNDRAWN = ((UsdLux.PortalLight, "portal light"), (UsdLux.GeometryLight, "geometry light"),
           (UsdLux.PluginLight, "plugin light"))


def _get(attr, tc):
    """The value at ``tc`` (the schema's fallback when unauthored)."""
    return attr.Get(tc) if attr else None


def _finite_nonneg(prim, name: str, value) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{prim.GetPath()}: {name} must be a finite number >= 0, got {v}")
    return v


def emission(prim, tc) -> np.ndarray:
    """intensity · 2^exposure · color (· blackbody) of a LightAPI prim, before normalize."""
    L = UsdLux.LightAPI(prim)
    inten = _finite_nonneg(prim, "inputs:intensity", _get(L.GetIntensityAttr(), tc))
    expo = float(_get(L.GetExposureAttr(), tc))
    if not math.isfinite(expo):
        raise ValueError(f"{prim.GetPath()}: inputs:exposure must be finite, got {expo}")
    col = np.array(_get(L.GetColorAttr(), tc), dtype=np.float64)
    if col.shape != (3,) or not np.all(np.isfinite(col)) or np.any(col < 0):
        raise ValueError(f"{prim.GetPath()}: inputs:color must be 3 finite values >= 0, got {col.tolist()}")
    if bool(_get(L.GetEnableColorTemperatureAttr(), tc)):
        T = float(_get(L.GetColorTemperatureAttr(), tc))
        if not T > 0:
            raise ValueError(f"{prim.GetPath()}: inputs:colorTemperature must be > 0 K, got {T}")
        col = col * np.array(UsdLux.BlackbodyTemperatureAsRgb(T), dtype=np.float64)
    return inten * 2.0 ** expo * col


def distant_size_factor(angle_deg: float) -> float:
    """sizeFactor of a normalized DistantLight of angular diameter ``angle_deg``."""
    th = min(max(math.radians(angle_deg) / 2.0, 0.0), math.pi)
    if th == 0.0:
        return 1.0
    s2 = math.sin(th) ** 2
    return s2 * math.pi if th <= math.pi / 2 else (2.0 - s2) * math.pi


def _axis_scales(M: np.ndarray) -> np.ndarray:
    """Lengths of the transformed local X, Y, Z axes."""
    return np.linalg.norm(M[:3, :3], axis=0)


def _area(kind: str, M: np.ndarray, radius=0.0, width=0.0, height=0.0, length=0.0) -> float:
    """World-space emitting area, the transform's scale included."""
    sx, sy, sz = _axis_scales(M)
    if kind == "sphere":
        r = radius * float(abs(np.linalg.det(M[:3, :3]))) ** (1.0 / 3.0)
        return 4.0 * math.pi * r * r
    if kind == "disk":
        return math.pi * radius * radius * float(np.linalg.norm(np.cross(M[:3, 0], M[:3, 1])))
    if kind == "rect":
        return width * height * float(np.linalg.norm(np.cross(M[:3, 0], M[:3, 1])))
    if kind == "cylinder":
        return 2.0 * math.pi * radius * math.sqrt(sy * sz) * length * sx
    return 1.0


def _link_is_everything(prim, name: str) -> bool:
    col = Usd.CollectionAPI(prim, name)
    inc = col.GetIncludeRootAttr().Get()
    has_rules = bool(col.GetIncludesRel().GetTargets() or col.GetExcludesRel().GetTargets())
    expr = col.GetMembershipExpressionAttr().Get() if hasattr(col, "GetMembershipExpressionAttr") else None
    return inc is not False and not has_rules and not (expr and str(expr))


def unsupported_features(prim, tc) -> tuple:
    """What this light asks for that the renderer does not do (see the module doc)."""
    out = []
    if not _link_is_everything(prim, "lightLink"):
        out.append("light linking (collection:lightLink)")
    if not _link_is_everything(prim, "shadowLink"):
        out.append("shadow linking (collection:shadowLink)")
    names = prim.GetPropertyNames()
    if prim.HasAPI(UsdLux.ShapingAPI) or any(n.startswith("inputs:shaping:") for n in names):
        ies = prim.GetAttribute("inputs:shaping:ies:file")
        out.append("IES profile (inputs:shaping:ies:file)" if ies and ies.HasAuthoredValue()
                   else "shaping (UsdLuxShapingAPI: cone, focus)")
    if prim.HasAPI(UsdLux.ShadowAPI) or any(n.startswith("inputs:shadow:") for n in names):
        out.append("shadow controls (UsdLuxShadowAPI)")
    L = UsdLux.LightAPI(prim)
    if L.GetFiltersRel().GetTargets():
        out.append("light filters (light:filters)")
    for getter, label in ((L.GetDiffuseAttr, "inputs:diffuse"), (L.GetSpecularAttr, "inputs:specular")):
        v = _get(getter(), tc)
        if v is not None and float(v) != 1.0:
            out.append(f"{label} = {float(v):g} (treated as 1)")
    if prim.IsA(UsdLux.DomeLight) or prim.IsA(UsdLux.DomeLight_1):
        rel = prim.GetRelationship("portals")
        if rel and rel.GetTargets():
            out.append("portals (portals)")
    for api, label in ((UsdLux.MeshLightAPI, "MeshLightAPI"), (UsdLux.VolumeLightAPI, "VolumeLightAPI")):
        if prim.HasAPI(api):
            out.append(f"{label} (the geometry is drawn, not its emission)")
    return tuple(out)


def _texture(prim, attr_name: str, tc) -> str:
    attr = prim.GetAttribute(attr_name)
    v = attr.Get(tc) if attr else None
    if v is None or not v.path:
        return ""
    if not v.resolvedPath:
        raise ValueError(f"{prim.GetPath()}.{attr_name}: {v.path!r} does not resolve")
    return str(v.resolvedPath)


def _dome_pole(prim, up_axis: str) -> str:
    """Top pole of the dome in its local frame: DomeLight is +Y; DomeLight_1 follows poleAxis."""
    if not prim.IsA(UsdLux.DomeLight_1):
        return "Y"
    pole = str(UsdLux.DomeLight_1(prim).GetPoleAxisAttr().Get() or "scene")
    return up_axis if pole == "scene" else pole


def read_light(prim, tc, up_axis: str = "Y") -> "LightData | None":
    """The :class:`LightData` of a UsdLux light prim at ``tc``; None for other prims.

    Errors (``ValueError``) name the prim, attribute and value."""
    from usdfire.render_model import LightData

    path = str(prim.GetPath())
    kind = next((k for cls, k in KINDS if prim.IsA(cls)), None)
    if kind is None:
        label = next((lab for cls, lab in UNDRAWN if prim.IsA(cls)), None)
        if label is None and (prim.HasAPI(UsdLux.MeshLightAPI) or prim.HasAPI(UsdLux.VolumeLightAPI)):
            label = "MeshLightAPI/VolumeLightAPI emission"
        if label is None:
            return None
        return LightData(path, "unsupported", np.eye(4), np.zeros(3), unsupported=(f"{label} (not drawn)",))
    M = world_matrix(prim, tc)
    L = emission(prim, tc)
    normalize = bool(_get(UsdLux.LightAPI(prim).GetNormalizeAttr(), tc))
    out = LightData(path, kind, M, L, unsupported=unsupported_features(prim, tc))
    if kind == "distant":
        a = float(_get(UsdLux.DistantLight(prim).GetAngleAttr(), tc))
        if not math.isfinite(a):
            raise ValueError(f"{path}: inputs:angle must be finite, got {a}")
        out.angle = min(max(a, 0.0), 360.0)
        size = distant_size_factor(out.angle) if normalize else 1.0
    elif kind == "dome":
        size = 1.0
        cls = UsdLux.DomeLight_1 if prim.IsA(UsdLux.DomeLight_1) else UsdLux.DomeLight
        out.texture = _texture(prim, "inputs:texture:file", tc)
        fmt = str(cls(prim).GetTextureFormatAttr().Get(tc) or "automatic")
        out.texture_format = fmt
        out.pole = _dome_pole(prim, up_axis)
        if out.texture and fmt not in ("automatic", "latlong"):
            out.unsupported += (f"inputs:texture:format = {fmt!r} (only latlong is read; the dome is "
                                "drawn as a uniform colour)",)
            out.texture = ""
    else:
        if kind == "sphere":
            sl = UsdLux.SphereLight(prim)
            out.radius = _finite_nonneg(prim, "inputs:radius", _get(sl.GetRadiusAttr(), tc))
            out.treat_as_point = bool(_get(sl.GetTreatAsPointAttr(), tc))
        elif kind == "disk":
            out.radius = _finite_nonneg(prim, "inputs:radius", _get(UsdLux.DiskLight(prim).GetRadiusAttr(), tc))
        elif kind == "rect":
            rl = UsdLux.RectLight(prim)
            out.width = _finite_nonneg(prim, "inputs:width", _get(rl.GetWidthAttr(), tc))
            out.height = _finite_nonneg(prim, "inputs:height", _get(rl.GetHeightAttr(), tc))
            out.texture = _texture(prim, "inputs:texture:file", tc)
        elif kind == "cylinder":
            cl = UsdLux.CylinderLight(prim)
            out.radius = _finite_nonneg(prim, "inputs:radius", _get(cl.GetRadiusAttr(), tc))
            out.length = _finite_nonneg(prim, "inputs:length", _get(cl.GetLengthAttr(), tc))
            if bool(_get(cl.GetTreatAsLineAttr(), tc)):
                out.unsupported += ("treatAsLine (drawn as the cylinder)",)
        size = _area(kind, M, out.radius, out.width, out.height, out.length) if normalize else 1.0
        if normalize and size <= 0:
            raise ValueError(f"{path}: inputs:normalize is on but the light's area is 0 "
                             f"(radius/width/height/length)")
    out.radiance = L / size
    if kind == "sphere":
        r_world = out.radius * float(abs(np.linalg.det(M[:3, :3]))) ** (1.0 / 3.0)
        out.point_intensity = out.radiance * math.pi * r_world * r_world
        if normalize and r_world == 0:
            out.point_intensity = L / 4.0      # the limit of a normalized sphere as r → 0
    return out


def is_light(prim) -> bool:
    """A prim with UsdLuxLightAPI (any light type, drawn or not)."""
    return prim.HasAPI(UsdLux.LightAPI) or any(prim.IsA(c) for c, _ in UNDRAWN)


__all__ = ["read_light", "emission", "distant_size_factor", "unsupported_features", "is_light"]
