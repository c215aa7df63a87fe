"""UsdLux light records (:class:`usdfire.render_model.LightData`, radiance in nits
as the schema defines it) → Mitsuba 3 emitters.

* **DistantLight** of angular diameter ``angle`` > 0: a disc of radiance L and
  half-angle θmax = angle/2, facing the scene from far away (distance
  :data:`DISTANT_FACTOR` × the scene's radius, radius D tan θmax). Mitsuba's
  ``directional`` emitter is a delta light; the disc is a real emitter of that
  finite solid angle, so it gives the schema's irradiance at normal incidence,
  E = L π sin²θmax, and soft shadows of the right width. (Across the scene the
  disc's direction varies by at most 1/DISTANT_FACTOR rad.) ``angle`` = 0 is the
  perfectly parallel light the schema describes: ``directional`` of irradiance L.
  Angles of 180° or more (more than a hemisphere) are drawn as a disc of 179°
  with a warning.
* **SphereLight**: a ``sphere`` area light of the world radius (the
  transform's mean scale); ``treatAsPoint``: a ``point`` light of the same
  power (intensity L π r²).
* **DiskLight**, **RectLight**: ``disk`` / ``rectangle`` area lights emitting
  along the prim's −Z; a RectLight's ``texture:file`` multiplies its radiance,
  u along the light's +X (the image's left edge at −X) and the image's top
  row at +Y.
* **CylinderLight**: a ``cylinder`` area light along the prim's X axis, no caps.
* **DomeLight**: ``constant`` environment, or ``envmap`` of its latlong
  ``texture:file`` times its radiance, oriented as the schema's OpenEXR
  convention says (top pole +Y; a ``poleAxis`` Z dome: top pole +Z, longitude 0
  towards −Y), then by the prim's rotation.

Mitsuba picks the emitter of a shadow ray by its ``sampling_weight``; each
emitter here gets the irradiance it would deliver at the scale of the scene
(:func:`set_sampling_weights`), so a sun among two dozen dim flame lights is
not sampled one time in 25, and a dim ember band (an emitting mesh) not one
time in three.

What the renderer cannot do (``LightData.unsupported``) is one
:class:`LightWarning` per light and reason; a stage without any light draws
surfaces lit only by the flames' and volumes' emission (:func:`no_light_warning`).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import trimesh

import mitsuba as mi

from usdfire.render_model import LightData

#: a distant light's disc sits this many scene radii away
DISTANT_FACTOR = 1000.0
#: the largest angular diameter a distant light is drawn with (degrees)
MAX_DISTANT_ANGLE = 179.0

#: a dome with poleAxis Z: Mitsuba's envmap frame (+Y top, +Z longitude 0) → top +Z, longitude 0 → −Y
POLE_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


class LightWarning(UserWarning):
    """A light asks for something the renderer does not do."""


_warned: set = set()


def warn_once(path: str, why: str) -> None:
    if (path, why) in _warned:
        return
    _warned.add((path, why))
    warnings.warn(f"{path}: {why}", LightWarning, stacklevel=3)


def no_light_warning(has_flames: bool) -> None:
    """The warning of a frame without any UsdLux light."""
    what = ("surfaces are lit by the flames (and emissive volumes) only" if has_flames
            else "only emission is drawn: surfaces render black")
    warn_once("<stage>", f"no UsdLux light on the stage: {what}; no default light is added "
              "(author a DomeLight or DistantLight to light it)")


def rgb(c) -> dict:
    """A Mitsuba ``rgb`` texture dict of a colour (3 floats)."""
    return {"type": "rgb", "value": [float(x) for x in c]}


def _xform(M: np.ndarray) -> "mi.ScalarTransform4f":
    return mi.ScalarTransform4f(np.asarray(M, dtype=np.float64).tolist())


def _frame(z: np.ndarray) -> np.ndarray:
    """3×3 rotation whose third column is the unit vector ``z``."""
    z = z / np.linalg.norm(z)
    a = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _rotation(M: np.ndarray) -> np.ndarray:
    """The rotation part of ``M`` (polar decomposition), as a 4×4."""
    u, _, vt = np.linalg.svd(M[:3, :3])
    R = np.eye(4)
    R[:3, :3] = u @ vt
    return R


def _area(L: np.ndarray, texture: str = "") -> dict:
    return {"type": "area", "radiance": _scaled_bitmap(texture, L) if texture else rgb(L)}


def _scaled_bitmap(path: str, L: np.ndarray) -> dict:
    """A bitmap texture of ``path`` (linear RGB) times the colour ``L``."""
    bmp = mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    data = np.array(bmp, dtype=np.float32) * np.asarray(L, dtype=np.float32)
    return {"type": "bitmap", "bitmap": mi.Bitmap(data), "raw": True}


def distant_dict(light: LightData, center: np.ndarray, radius: float) -> dict:
    """A DistantLight: the far disc of its angle, or ``directional`` at angle 0."""
    dirn = light.to_world[:3, :3] @ np.array([0.0, 0.0, -1.0])     # where the light travels
    dirn = dirn / np.linalg.norm(dirn)
    L = light.radiance
    if light.angle <= 0.0:
        return {"type": "directional", "direction": dirn.tolist(), "irradiance": rgb(L)}
    angle = light.angle
    if angle > MAX_DISTANT_ANGLE:
        warn_once(light.path, f"inputs:angle = {angle:g}° is drawn as {MAX_DISTANT_ANGLE:g}° (a disc)")
        angle = MAX_DISTANT_ANGLE
    th = math.radians(angle) / 2.0
    D = DISTANT_FACTOR * max(radius, 1e-6)
    M = np.eye(4)
    M[:3, :3] = _frame(dirn) * (D * math.tan(th))                   # disc normal = dirn (faces the scene)
    M[:3, 3] = center - dirn * D
    return {"type": "disk", "to_world": _xform(M), "emitter": _area(L)}


def light_dict(light: LightData, center=np.zeros(3), radius: float = 1.0) -> dict | None:
    """The Mitsuba emitter (or emitting shape) of a light record; None for a light
    that draws nothing. ``center``, ``radius``: the scene's bounding sphere (for
    distant lights)."""
    for why in light.unsupported:
        warn_once(light.path, f"{why}: not supported by the renderer, ignored")
    M, L = light.to_world, light.radiance
    if light.kind == "unsupported":
        return None
    if light.kind == "distant":
        return distant_dict(light, np.asarray(center, float), float(radius))
    if light.kind == "sphere":
        r = light.radius * float(abs(np.linalg.det(M[:3, :3]))) ** (1.0 / 3.0)
        if light.treat_as_point:
            return {"type": "point", "position": M[:3, 3].tolist(), "intensity": rgb(light.point_intensity)}
        if r <= 0:
            warn_once(light.path, "inputs:radius is 0 and treatAsPoint is off: a sphere of no area emits nothing")
            return None
        return {"type": "sphere", "center": M[:3, 3].tolist(), "radius": r, "emitter": _area(L)}
    if light.kind in ("disk", "rect"):
        if light.kind == "disk":
            S = np.diag([light.radius, -light.radius, -1.0, 1.0])          # 180° about X: normal → −Z
            shape = "disk"
        else:
            S = np.diag([0.5 * light.width, -0.5 * light.height, -1.0, 1.0])
            shape = "rectangle"
        if not np.any(np.diag(S)[:2]):
            return None
        return {"type": shape, "to_world": _xform(M @ S), "emitter": _area(L, light.texture)}
    if light.kind == "cylinder":
        R = np.array([[0, 0, 1.0, 0], [1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])   # local z → X
        S = np.diag([light.radius, light.radius, light.length, 1.0])
        S[2, 3] = -0.5 * light.length
        if light.radius <= 0 or light.length <= 0:
            return None
        return {"type": "cylinder", "to_world": _xform(M @ R @ S), "emitter": _area(L)}
    if light.kind == "dome":
        if not light.texture:
            return {"type": "constant", "radiance": rgb(L)}
        R = _rotation(M) @ (POLE_Z if light.pole == "Z" else np.eye(4))
        bmp = mi.Bitmap(light.texture).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32,
                                               srgb_gamma=False)
        data = np.array(bmp, dtype=np.float32) * np.asarray(L, dtype=np.float32)
        return {"type": "envmap", "bitmap": mi.Bitmap(data), "to_world": _xform(R)}
    raise ValueError(f"{light.path}: unknown light kind {light.kind!r}")


def _irradiance_scale(d: dict, center: np.ndarray, radius: float) -> float:
    """Irradiance an emitter dict delivers at the scene's scale (its bounding sphere)."""
    R2 = max(radius, 1e-9) ** 2
    t = d["type"]
    if t == "directional":
        return float(np.mean(d["irradiance"]["value"]))
    if t == "constant":
        return math.pi * float(np.mean(d["radiance"]["value"]))
    if t == "envmap":
        return math.pi * float(np.mean(np.array(d["bitmap"])))
    if t == "point":
        return float(np.mean(d["intensity"]["value"])) / R2
    em = d.get("emitter", {}).get("radiance", {})
    L = float(np.mean(em["value"])) if "value" in em else float(np.mean(np.array(em["bitmap"])))
    if t == "sphere":
        return L * math.pi * d["radius"] ** 2 / R2
    M = np.array(d["to_world"].matrix, dtype=np.float64)[:3, :3]
    area = float(np.linalg.norm(np.cross(M[:, 0], M[:, 1])))   # disk/rectangle: local unit frame
    if t == "disk":
        dist2 = float(np.sum((np.array(d["to_world"].matrix, dtype=np.float64)[:3, 3] - center) ** 2))
        solid = math.pi * area / max(dist2, R2)
        return L * solid if area > 0 else 0.0
    if t == "rectangle":
        return L * 4.0 * area / R2
    if t == "cylinder":
        return L * 2.0 * float(np.linalg.norm(M[:, 0])) * float(np.linalg.norm(M[:, 2])) / R2
    return 1.0


def mesh_irradiance_scale(mesh, radius: float) -> float:
    """∫ L dA / R² of an emitting ``mi.Mesh`` whose area light reads the per-vertex
    radiance attribute ``vertex_ember`` (the glowing char of :mod:`usdfire.render.char`):
    the irradiance it delivers at the scene's scale (mean of the channels, radiance
    linear over each triangle). 1 for another emitting mesh (radiance unknown here)."""
    if not mesh.has_attribute("vertex_ember"):
        return 1.0
    P = np.array(mesh.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
    F = np.array(mesh.faces_buffer(), dtype=np.int64).reshape(-1, 3)
    L = np.array(mesh.attribute_buffer("vertex_ember"), dtype=np.float64).reshape(-1, 3).mean(1)
    area = trimesh.triangles.area(P[F])
    return float(np.sum(area * L[F].mean(1))) / max(radius, 1e-9) ** 2


def set_sampling_weights(scene_dict: dict, keys: list[str], center, radius: float) -> None:
    """Give the emitters under ``keys`` a ``sampling_weight`` ∝ their irradiance at the
    scene's scale (relative to the largest; at least 1e-3 so none is starved).

    An entry is an emitter dict, an emitting shape dict, or a loaded emitting
    ``mi.Mesh`` (:func:`mesh_irradiance_scale`; its weight is set in place): an
    ember band then draws shadow rays in proportion to its light, not one in
    every few of every surface's samples as a weight of 1 among dim lights would."""
    c = np.asarray(center, dtype=np.float64)
    w = {k: (mesh_irradiance_scale(scene_dict[k], radius) if isinstance(scene_dict[k], mi.Mesh)
             else _irradiance_scale(scene_dict[k], c, radius)) for k in keys}
    top = max(w.values(), default=0.0)
    if top <= 0:
        return
    for k, v in w.items():
        weight = float(max(v / top, 1e-3))
        if isinstance(scene_dict[k], mi.Mesh):
            params = mi.traverse(scene_dict[k])
            params["emitter.sampling_weight"] = weight
            params.update()
            continue
        target = scene_dict[k]["emitter"] if "emitter" in scene_dict[k] else scene_dict[k]
        target["sampling_weight"] = weight
