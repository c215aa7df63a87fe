"""What a stage holds at one time code → Mitsuba 3 scene dictionary.

:func:`usdfire.stage.render_read.read_frame` reads the stage into the plain
records of :mod:`usdfire.render_model`; :func:`scene_from_frame` turns those
into Mitsuba objects and never touches ``pxr`` (a test can build a
:class:`~usdfire.render_model.RenderFrame` by hand). Reading a stage is the job of
:mod:`usdfire.render_stage`; this module never sees one.

What is translated (world transforms applied, at ``time``):

* **Camera**: a ``UsdGeom.Camera`` (the ``camera`` argument, else the first
  camera on the stage) → ``perspective`` sensor. fov_x = 2 atan(H / 2f) with
  H = horizontalAperture, f = focalLength (both in mm, so units cancel);
  near/far from ``clippingRange``. USD cameras look down −Z with +Y up and +X
  to the right; Mitsuba's look down +Z with +X to the *left*, hence
  to_world = M_usd · diag(−1, 1, −1). No camera: a default view framing the
  stage bounds.
* **Meshes** (``UsdGeom.Mesh``, fan-triangulated, ``leftHanded`` flipped) as
  ``mi.Mesh`` with a per-vertex colour attribute ``vertex_color`` shaded by a
  two-sided diffuse BSDF. Base colour (:mod:`usdfire.render.materials`): the bound
  ``UsdPreviewSurface``'s ``inputs:diffuseColor``, a value or a connected
  ``UsdUVTexture`` sampled at the ``st`` primvar, else ``primvars:displayColor``
  (constant, uniform averaged, vertex), else 0.18 grey; one warning per
  unreadable material. ``catmullClark`` (USD's fallback) and ``loop`` meshes are
  control cages, refined by Loop subdivision before they reach Mitsuba
  (:mod:`usdfire.render.subdivision`; the simulation runs on the cage). ``Sphere`` and
  ``Cube`` gprims become Mitsuba ``sphere``/``cube`` shapes.
* **Char**: with ``primvars:fire:ignitionTime`` (vertex, time codes; +inf =
  never) and ``fire:fuel:burnDuration`` (seconds, default 4), the burnt
  fraction b = clamp((t − t_ign) / (burnDuration · fps), 0, 1) blends the
  vertex colour from its base colour to ``CHAR_COLOR``.
* **Lights** (``UsdLux`` as the schema defines them, radiance in nits):
  :mod:`usdfire.render.lights` (DistantLight as a far disc of its angle, Sphere, Disk,
  Rect, Cylinder area lights, DomeLight as a constant or latlong environment);
  one warning per light for what the renderer cannot do, and one for a stage
  without lights.
* **Instances**: native instances and PointInstancers as one Mitsuba
  ``shapegroup`` per prototype and one ``instance`` per copy (:mod:`usdfire.render.instances`).
* **Flames**: the ``Flames`` BasisCurves of each ``FireSimulation`` prim
  (fallback: any BasisCurves whose path ends in ``/Flames``), with the sim
  prim's ``fire:look:*`` attributes, read by
  :func:`usdfire.stage.read.read_look`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdfire.backend import MITSUBA_VARIANT, from_numpy
import mitsuba as mi

from usdfire.render.field import FlameSkeletons
from usdfire.render.materials import DEFAULT_GREY, colors_of  # noqa: F401  (DEFAULT_GREY re-exported)
from usdfire.render.lights import light_dict, no_light_warning, rgb, set_sampling_weights
from usdfire.render.subdivision import refine_cage
from usdfire.render.units import RenderUnits, flame_radiance
from usdfire.model import Look
from usdfire.render_model import CameraData, LightData, MeshData, RenderFrame, ShapeData

from usdfire.render.picture_mesh import CHAR_COLOR, picture_mesh  # noqa: F401  (CHAR_COLOR re-exported)


def pick_variant(variant: str | None, force_scalar: bool) -> str:
    """``variant`` or the backend's (llvm_ad_rgb / cuda_ad_rgb); scalar variants
    are refused unless ``force_scalar`` (they run one ray at a time, and the
    layered-flames march is written for vectorised variants)."""
    v = variant or MITSUBA_VARIANT
    if v not in mi.variants():
        raise ValueError(f"Mitsuba variant {v!r} is not available; have {mi.variants()}")
    if v.startswith("scalar_") and not force_scalar:
        raise ValueError(f"Mitsuba variant {v!r} is scalar (one ray at a time, far too slow for "
                         f"ray-marched flames); use llvm_ad_rgb or cuda_ad_rgb, or pass "
                         f"force_scalar=True (--force-scalar) to insist")
    return v


def ensure_variant(variant: str | None = None) -> str:
    """Set ``variant``; without one keep the current variant, or set
    ``usdfire.backend.MITSUBA_VARIANT`` if none is set yet."""
    want = variant or mi.variant() or MITSUBA_VARIANT
    if mi.variant() != want:
        mi.set_variant(want)
    return want


# --------------------------------------------------------------------------- helpers
def _xf(points: np.ndarray, M: np.ndarray) -> np.ndarray:
    return points @ M[:3, :3].T + M[:3, 3]


def _to_world(M: np.ndarray) -> "mi.ScalarTransform4f":
    return mi.ScalarTransform4f(M.tolist())


def char_fraction(ignition_codes: np.ndarray, time_code: float, burn_duration_s: float,
                  fps: float) -> np.ndarray:
    """Burnt fraction per vertex in [0, 1]: 0 before ignition, 1 after burnDuration."""
    ig = np.asarray(ignition_codes, dtype=np.float64)
    dur = max(burn_duration_s * fps, 1e-9)
    with np.errstate(invalid="ignore"):
        b = (time_code - ig) / dur
    b = np.where(np.isfinite(ig), b, 0.0)
    return np.clip(b, 0.0, 1.0)


def skeletons(flames: FlameSkeletons | None) -> FlameSkeletons:
    """``flames``, or no flames for None."""
    return FlameSkeletons(np.zeros((0, 3)), np.zeros(0, np.int64)) if flames is None else flames


# --------------------------------------------------------------------------- the scene
@dataclass
class FrameScene:
    """What :func:`scene_from_frame` returns: the Mitsuba dict plus the fire data."""

    scene_dict: dict
    flames: FlameSkeletons
    look: Look
    bounds: tuple[np.ndarray, np.ndarray]          #: world bbox of the geometry
    camera_path: str = ""
    prim_keys: dict = field(default_factory=dict)  #: prim path -> key in scene_dict
    exposure_scale: float = 1.0                    #: the camera's linear exposure, applied to the film


def sensor_dict(cam: CameraData | None, res, bounds, up_axis: str = "Y") -> tuple[dict, str]:
    """(perspective sensor, camera path) of ``cam``; None: a default view framing ``bounds``."""
    w, h = res
    film = {"type": "hdrfilm", "width": int(w), "height": int(h), "rfilter": {"type": "gaussian"},
            "pixel_format": "rgb"}
    if cam is None:
        lo, hi = bounds
        c = 0.5 * (lo + hi)
        rad = max(float(np.linalg.norm(hi - lo)) * 0.5, 1e-3)
        up = [0, 1, 0] if up_axis == "Y" else [0, 0, 1]
        fwd = np.array([0, 0, 1.0]) if up[1] else np.array([0, -1.0, 0])
        eye = c + fwd * rad * 2.6 + np.array(up) * rad * 0.5
        return {"type": "perspective", "fov": 40.0, "fov_axis": "x",
                "near_clip": rad * 0.01, "far_clip": rad * 100,
                "to_world": mi.ScalarTransform4f().look_at(origin=eye.tolist(), target=c.tolist(), up=up),
                "film": film}, ""
    M = cam.to_world @ np.diag([-1.0, 1.0, -1.0, 1.0])
    return {"type": "perspective", "fov": cam.fov_x, "fov_axis": "x",
            "near_clip": cam.near, "far_clip": cam.far,
            "to_world": _to_world(M), "film": film}, cam.path


def mesh_shape(mesh: MeshData, time: float, fps: float, detail: float = 0.0,
               exposure: float = 0.0) -> tuple[object, np.ndarray]:
    """(mi.Mesh, (V, 3) world points) of a mesh record: subdivided, smooth-shaded,
    charred along the front to within ``detail`` stage units, embers emitting
    (:mod:`render.picture_mesh`)."""
    pm = picture_mesh(mesh, time, fps, detail, exposure)
    Pw, tris = pm.points, pm.tris
    props = mi.Properties()
    props["bsdf"] = mi.load_dict({"type": "twosided", "bsdf": {
        "type": "diffuse", "reflectance": {"type": "mesh_attribute", "name": "vertex_color"}}})
    if pm.ember is not None:
        props["emitter"] = mi.load_dict({"type": "area", "radiance": {
            "type": "mesh_attribute", "name": "vertex_ember"}})
    m = mi.Mesh(mesh.path, len(Pw), len(tris), props, True, False)
    params = mi.traverse(m)
    params["vertex_positions"] = from_numpy(mi.Float, Pw)
    params["vertex_normals"] = from_numpy(mi.Float, pm.normals)
    params["faces"] = from_numpy(mi.UInt32, tris)
    params.update()
    m.add_attribute("vertex_color", 3, from_numpy(mi.Float, pm.color))
    if pm.ember is not None:
        m.add_attribute("vertex_ember", 3, from_numpy(mi.Float, pm.ember))
    return m, Pw


def pixel_footprint(cam: CameraData | None, resolution, lo: np.ndarray, hi: np.ndarray) -> float:
    """The size of one pixel (stage units) at the nearest point of the box [lo, hi]
    seen from ``cam`` (no camera: the box diagonal / 1000); the char refinement's detail."""
    diag = float(np.linalg.norm(hi - lo))
    if cam is None or not np.all(np.isfinite(lo)):
        return diag / 1000.0
    eye = cam.to_world[:3, 3]
    near = np.clip(eye, lo, hi)
    dist = max(float(np.linalg.norm(near - eye)), cam.near, 1e-6)
    return 2.0 * dist * np.tan(np.radians(cam.fov_x) / 2.0) / max(int(resolution[0]), 1)


def shape_dict(shape: ShapeData) -> tuple[dict, np.ndarray]:
    """(Mitsuba sphere/cube dict, (2, 3) world corners of its bounds)."""
    color = colors_of(shape.color, shape.color_scope)
    col = (color[0].sample(color[1]) if isinstance(color, tuple) else color)[0]
    d = {"type": shape.kind, "to_world": _to_world(shape.to_world),
         "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": rgb(col)}}}
    return d, _xf(np.array([[-1, -1, -1], [1, 1, 1.0]]), shape.to_world)


def shape_of(item, time: float, fps: float):
    """(Mitsuba mesh or shape dict, (N, 3) points) of a MeshData or ShapeData record."""
    return mesh_shape(item, time, fps) if isinstance(item, MeshData) else shape_dict(item)


def flame_lights(flames: FlameSkeletons, look: Look, scale: float = 1.0,
                 max_lights: int = 24) -> list[dict]:
    """Point emitters that let flames light the scene.

    Each skeleton gets light at 40 % of its arc length (the bright body of a
    flame), of the intensity its emission as rendered gives
    (:meth:`usdfire.render.units.RenderUnits.flame_intensity`): I = scale · L · w · d,
    L the flame body's radiance (:func:`usdfire.render.units.flame_radiance`), w its
    width (the curve's, else d · the simulation's root width ratio) and d its
    length, both stage units, so the irradiance I / r² is the same in any
    unit. Lights closer than two flame lengths are merged (power summed) until
    at most ``max_lights`` remain, which keeps the variance of emitter sampling low. A merged light
    sits at the member light nearest the cell's power-weighted centre: the centre
    itself of flames standing round a convex fuel lies inside or just on its
    surface, where a point light's 1/r² fall-off makes a pixel-sized spot
    thousands of times too bright.
    """
    n = len(flames)
    if n == 0 or scale <= 0 or look.intensity <= 0:
        return []
    d = flames.lengths
    off = flames.offsets
    ok = np.nonzero((flames.counts >= 2) & (d > 0))[0]
    if ok.size == 0:
        return []
    P = flames.points
    # point at 40 % arc length of each curve (vectorised over curves)
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    cs = np.concatenate([[0.0], np.cumsum(seg)])
    target = cs[off[ok]] + 0.4 * d[ok]
    j = np.searchsorted(cs, target, side="right") - 1
    j = np.clip(j, off[ok], off[ok] + flames.counts[ok] - 2)
    t = np.clip((target - cs[j]) / np.maximum(cs[j + 1] - cs[j], 1e-12), 0, 1)
    pos = P[j] + t[:, None] * (P[j + 1] - P[j])
    from usdfire.render_model import WIDTH_RATIO

    w = flames.widths[ok] if flames.widths is not None else np.zeros(ok.size)
    w = np.where(w > 0, w, d[ok] * WIDTH_RATIO)
    power = scale * RenderUnits.flame_intensity(np.ones((ok.size, 1)), w, d[ok])[:, 0]
    # merge lights on a coarse grid (cell = 2 median flame lengths, grown until
    # at most max_lights cells): power summed, position power-weighted
    cell = 2.0 * float(np.median(d[ok]))
    while True:
        key = np.floor(pos / cell).astype(np.int64)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        if inv.max() + 1 <= max_lights:
            break
        cell *= 1.5
    m = inv.max() + 1
    pw = np.bincount(inv, weights=power, minlength=m)
    mean = np.stack([np.bincount(inv, weights=power * pos[:, c], minlength=m) for c in range(3)], 1)
    mean = mean / np.maximum(pw, 1e-30)[:, None]
    gap = np.einsum("ij,ij->i", pos - mean[inv], pos - mean[inv])
    order = np.lexsort((gap, inv))                  # by cell, nearest to its centre first
    first = order[np.r_[True, inv[order][1:] != inv[order][:-1]]]
    member = np.empty((m, 3))
    member[inv[first]] = pos[first]
    pos = member
    power = pw
    body = flame_radiance(look)
    return [{"type": "point", "position": p.tolist(), "intensity": rgb(body * w)}
            for p, w in zip(pos, power)]


def scene_from_frame(frame: RenderFrame, resolution: tuple[int, int] = (640, 360),
                     flame_light_scale: float = 1.0, max_flame_lights: int = 24,
                     flames: FlameSkeletons | None = None) -> FrameScene:
    """Translate the plain records of one frame (see the module doc); ``flames``
    replaces ``frame.flames`` (motion blur blends two time samples)."""
    ensure_variant()
    d: dict = {"type": "scene"}
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    n = 0
    keys: dict = {}
    lights = []
    for path, item in frame.prims:
        key = f"s{n:04d}"
        keys[path] = key
        if isinstance(item, MeshData):
            Pl = _xf(item.points, item.to_world)
            detail = pixel_footprint(frame.camera, resolution, Pl.min(0), Pl.max(0))
            m, Pw = mesh_shape(item, frame.time, frame.fps, detail, frame.look.exposure)
            d[key] = m
            lo = np.minimum(lo, Pw.min(0)); hi = np.maximum(hi, Pw.max(0))
            n += 1
        elif isinstance(item, ShapeData):
            d[key], c = shape_dict(item)
            lo = np.minimum(lo, c.min(0)); hi = np.maximum(hi, c.max(0))
            n += 1
        elif isinstance(item, LightData):
            lights.append((key, item))
            n += 1
    if frame.instances:
        from usdfire.render.instances import instance_entries

        entries, ilo, ihi = instance_entries(frame.instances, lambda item: shape_of(item, frame.time, frame.fps))
        d.update(entries)
        lo, hi = np.minimum(lo, ilo), np.maximum(hi, ihi)
    fl = flames if flames is not None else skeletons(frame.flames)
    look = frame.look
    if len(fl):
        lo = np.minimum(lo, fl.points.min(0)); hi = np.maximum(hi, fl.points.max(0))
    if not np.all(np.isfinite(lo)):
        lo, hi = -np.ones(3), np.ones(3)
    center, radius = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
    for key, item in lights:
        emitter = light_dict(item, center, radius)
        if emitter is not None:
            d[key] = emitter
    if not any(item.kind != "unsupported" for _, item in lights):
        no_light_warning(len(fl) > 0)
    for i, L in enumerate(flame_lights(fl, look, flame_light_scale, max_flame_lights)):
        d[f"flame_light_{i:04d}"] = L
    glowing = [k for k in keys.values() if isinstance(d.get(k), mi.Mesh) and d[k].emitter() is not None]
    set_sampling_weights(d, [k for k, _ in lights if k in d] + [k for k in d if k.startswith("flame_light_")]
                         + glowing, center, radius)
    sensor, cam_path = sensor_dict(frame.camera, resolution, (lo, hi), frame.up_axis)
    # Stratified (multi-jittered) samples within each pixel, noise still independent between
    # pixels (what the denoiser needs): the march's jitter and the light choice, spread over the
    # pixel's samples, leave the 4 spp fire layer ~2.4x less noisy than independent samples.
    sensor["sampler"] = {"type": "multijitter", "sample_count": 4}
    d["sensor"] = sensor
    return FrameScene(d, fl, look, (lo, hi), cam_path,
                      {p: k for p, k in keys.items() if k in d}, frame.exposure_scale)
