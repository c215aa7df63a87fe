"""Composed USD stage → Mitsuba 3 scene dictionary, at one time code.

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
  two-sided diffuse BSDF. Base colour (:mod:`render.materials`): the bound
  ``UsdPreviewSurface``'s ``inputs:diffuseColor``, a value or a connected
  ``UsdUVTexture`` sampled at the ``st`` primvar, else ``primvars:displayColor``
  (constant, uniform averaged, vertex), else 0.18 grey; one warning per
  unreadable material. ``catmullClark`` (USD's fallback) and ``loop`` meshes are
  control cages, refined by Loop subdivision before they reach Mitsuba
  (:mod:`render.subdivision`; the simulation runs on the cage). ``Sphere`` and
  ``Cube`` gprims become Mitsuba ``sphere``/``cube`` shapes.
* **Char**: with ``primvars:fire:ignitionTime`` (vertex, time codes; +inf =
  never) and ``fire:fuel:burnDuration`` (seconds, default 4), the burnt
  fraction b = clamp((t − t_ign) / (burnDuration · fps), 0, 1) blends the
  vertex colour from its base colour to ``CHAR_COLOR``.
* **Lights** (``UsdLux``, radiance = intensity · 2^exposure · color):
  DistantLight → ``directional`` (irradiance, along the prim's −Z);
  SphereLight → ``sphere`` area light of that radius (``point`` with that
  intensity if radius 0 or ``treatAsPoint``); RectLight → ``rectangle`` area
  light emitting along −Z; DomeLight → ``constant`` environment.
* **Flames**: the ``Flames`` BasisCurves of each ``FireSimulation`` prim
  (fallback: any BasisCurves whose path ends in ``/Flames``), with the sim
  prim's ``fire:look:*`` attributes, read by
  :func:`usdfire.stage.read.read_look`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import usdfire  # noqa: F401  (registers the usdFire schema plug-in when available)
from usdfire.backend import MITSUBA_VARIANT
import mitsuba as mi

from render.field import FlameSkeletons
from render.materials import DEFAULT_GREY, surface_color
from render.subdivision import refine_cage
from usdfire import tokens as T
from usdfire.model import Look
from usdfire.fields.triangulate import triangulate
from usdfire.stage.read import read_look

from pxr import Gf, Usd, UsdGeom, UsdLux, UsdShade  # noqa: E402

CHAR_COLOR = np.array([0.025, 0.02, 0.018])


def ensure_variant(variant: str | None = None) -> str:
    """Set ``variant``; without one keep the current variant, or set
    ``usdfire.backend.MITSUBA_VARIANT`` if none is set yet."""
    want = variant or mi.variant() or MITSUBA_VARIANT
    if mi.variant() != want:
        mi.set_variant(want)
    return want


# --------------------------------------------------------------------------- helpers
def _mat(m: Gf.Matrix4d) -> np.ndarray:
    """USD row-vector matrix → numpy column-vector 4×4."""
    return np.array(m, dtype=np.float64).T


def _xf(points: np.ndarray, M: np.ndarray) -> np.ndarray:
    return points @ M[:3, :3].T + M[:3, 3]


def _to_world(M: np.ndarray) -> "mi.ScalarTransform4f":
    return mi.ScalarTransform4f(M.tolist())


def _light_radiance(prim: Usd.Prim, time) -> np.ndarray:
    L = UsdLux.LightAPI(prim)
    inten = L.GetIntensityAttr().Get(time)
    expo = L.GetExposureAttr().Get(time)
    col = L.GetColorAttr().Get(time)
    inten = 1.0 if inten is None else float(inten)
    expo = 0.0 if expo is None else float(expo)
    col = np.ones(3) if col is None else np.array(col, dtype=np.float64)
    if inten < 0 or not np.isfinite(inten):
        raise ValueError(f"{prim.GetPath()}: inputs:intensity must be >= 0, got {inten}")
    return inten * 2.0 ** expo * col


def _rgb(c) -> dict:
    return {"type": "rgb", "value": [float(x) for x in c]}


def _base_color(prim: Usd.Prim, time, nverts: int) -> np.ndarray:
    """(V, 3) per-vertex base colour (material diffuseColor > displayColor > grey);
    a texture is sampled at the authored vertices (:mod:`render.materials`)."""
    color = surface_color(prim, time, nverts)
    if isinstance(color, tuple):
        tex, st = color
        return tex.sample(st)
    return color


def char_fraction(ignition_codes: np.ndarray, time_code: float, burn_duration_s: float,
                  fps: float) -> np.ndarray:
    """Burnt fraction per vertex in [0, 1]: 0 before ignition, 1 after burnDuration."""
    ig = np.asarray(ignition_codes, dtype=np.float64)
    dur = max(burn_duration_s * fps, 1e-9)
    with np.errstate(invalid="ignore"):
        b = (time_code - ig) / dur
    b = np.where(np.isfinite(ig), b, 0.0)
    return np.clip(b, 0.0, 1.0)


# --------------------------------------------------------------------------- the scene
@dataclass
class FrameScene:
    """What :func:`build_scene` returns: the Mitsuba dict plus the fire data."""

    scene_dict: dict
    flames: FlameSkeletons
    look: Look
    bounds: tuple[np.ndarray, np.ndarray]          #: world bbox of the geometry
    camera_path: str = ""
    prim_keys: dict = field(default_factory=dict)  #: prim path -> key in scene_dict


def _camera(stage: Usd.Stage, time, camera: str | None, res, bounds):
    w, h = res
    if camera:
        prim = stage.GetPrimAtPath(camera)
        if not prim or not prim.IsA(UsdGeom.Camera):
            raise ValueError(f"{camera}: not a UsdGeom.Camera on the stage")
    else:
        prim = next((p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)), None)
    film = {"type": "hdrfilm", "width": int(w), "height": int(h), "rfilter": {"type": "gaussian"},
            "pixel_format": "rgb"}
    if prim is None:
        lo, hi = bounds
        c = 0.5 * (lo + hi)
        rad = max(float(np.linalg.norm(hi - lo)) * 0.5, 1e-3)
        up = [0, 1, 0] if UsdGeom.GetStageUpAxis(stage) == "Y" else [0, 0, 1]
        fwd = np.array([0, 0, 1.0]) if up[1] else np.array([0, -1.0, 0])
        eye = c + fwd * rad * 2.6 + np.array(up) * rad * 0.5
        return {"type": "perspective", "fov": 40.0, "fov_axis": "x",
                "near_clip": rad * 0.01, "far_clip": rad * 100,
                "to_world": mi.ScalarTransform4f().look_at(origin=eye.tolist(), target=c.tolist(), up=up),
                "film": film}, ""
    cam = UsdGeom.Camera(prim).GetCamera(time)
    f = float(cam.focalLength)
    H = float(cam.horizontalAperture)
    if f <= 0 or H <= 0:
        raise ValueError(f"{prim.GetPath()}: focalLength {f} and horizontalAperture {H} must be > 0")
    fov = math.degrees(2.0 * math.atan(0.5 * H / f))
    rng = cam.clippingRange
    M = _mat(cam.transform) @ np.diag([-1.0, 1.0, -1.0, 1.0])
    return {"type": "perspective", "fov": fov, "fov_axis": "x",
            "near_clip": float(max(rng.min, 1e-5)), "far_clip": float(rng.max),
            "to_world": _to_world(M), "film": film}, str(prim.GetPath())


def _mesh_shape(prim: Usd.Prim, time, fps: float) -> tuple[object, np.ndarray]:
    mesh = UsdGeom.Mesh(prim)
    pts = mesh.GetPointsAttr().Get(time)
    counts = mesh.GetFaceVertexCountsAttr().Get(time)
    idx = mesh.GetFaceVertexIndicesAttr().Get(time)
    if pts is None or counts is None or idx is None or len(pts) == 0:
        return None, np.zeros((0, 3))
    P = np.array(pts, dtype=np.float64)
    tris = triangulate(np.array(counts), np.array(idx))
    if tris.size == 0:
        return None, np.zeros((0, 3))
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        tris = tris[:, [0, 2, 1]]
    M = _mat(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time))
    color = surface_color(prim, time, len(P), np.asarray(idx))
    attrs = {"color": color} if not isinstance(color, tuple) else {"st": color[1]}
    ig = UsdGeom.PrimvarsAPI(prim).GetPrimvar(T.PRIMVAR_IGNITION_TIME)
    if ig and ig.HasValue():
        vals = np.array(ig.Get(time), dtype=np.float64)
        if vals.shape != (len(P),):
            raise ValueError(f"{prim.GetPath()}: {T.PRIMVAR_IGNITION_TIME} has {vals.size} "
                             f"values for {len(P)} points (vertex interpolation expected)")
        dur_attr = prim.GetAttribute(T.FUEL_BURN_DURATION)
        dur = float(dur_attr.Get()) if dur_attr and dur_attr.HasValue() else 4.0
        if not dur > 0:
            raise ValueError(f"{prim.GetPath()}: {T.FUEL_BURN_DURATION} must be > 0, got {dur}")
        attrs["char"] = char_fraction(vals, float(time.GetValue()), dur, fps)
    # subdivision surfaces: refine the cage (positions and the per-vertex values) for the picture
    scheme = str(mesh.GetSubdivisionSchemeAttr().Get() or "catmullClark")
    P, tris, attrs = refine_cage(str(prim.GetPath()), P, tris, scheme, attrs)
    Pw = _xf(P, M)
    color = color[0].sample(attrs["st"]) if isinstance(color, tuple) else attrs["color"]
    if "char" in attrs:
        b = np.clip(attrs["char"], 0.0, 1.0)[:, None]
        color = color * (1.0 - b) + CHAR_COLOR * b
    props = mi.Properties()
    props["bsdf"] = mi.load_dict({"type": "twosided", "bsdf": {
        "type": "diffuse", "reflectance": {"type": "mesh_attribute", "name": "vertex_color"}}})
    m = mi.Mesh(str(prim.GetPath()), len(Pw), len(tris), props, False, False)
    params = mi.traverse(m)
    params["vertex_positions"] = mi.Float(Pw.astype(np.float32).ravel())
    params["faces"] = mi.UInt32(tris.astype(np.uint32).ravel())
    params.update()
    m.add_attribute("vertex_color", 3, mi.Float(np.clip(color, 0, 1).astype(np.float32).ravel()))
    return m, Pw


def read_flames(stage: Usd.Stage, time) -> tuple[FlameSkeletons, Usd.Prim | None]:
    """All flame skeletons (world space) at ``time`` and the sim prim they belong to."""
    sims = [p for p in stage.Traverse() if p.GetTypeName() == T.FIRE_SIMULATION]
    curves = []
    for s in sims:
        c = s.GetChild(T.OUT_FLAMES)
        if c and c.IsA(UsdGeom.BasisCurves):
            curves.append((c, s))
    if not curves:
        curves = [(p, p.GetParent()) for p in stage.Traverse()
                  if p.IsA(UsdGeom.BasisCurves) and str(p.GetPath()).endswith("/" + T.OUT_FLAMES)]
    pts_all, cnt_all, wid_all, age_all, det_all, id_all = [], [], [], [], [], []
    for c, _ in curves:
        bc = UsdGeom.BasisCurves(c)
        pts = bc.GetPointsAttr().Get(time)
        cnt = bc.GetCurveVertexCountsAttr().Get(time)
        if pts is None or cnt is None or len(cnt) == 0:
            continue
        P = np.array(pts, dtype=np.float64).reshape(-1, 3)
        C = np.array(cnt, dtype=np.int64)
        if C.sum() != len(P):
            raise ValueError(f"{c.GetPath()}: curveVertexCounts sums to {C.sum()} but points has "
                             f"{len(P)} entries at time {time}")
        M = _mat(UsdGeom.Xformable(c).ComputeLocalToWorldTransform(time))
        P = _xf(P, M)
        off = np.concatenate([[0], np.cumsum(C)[:-1]])
        w = bc.GetWidthsAttr().Get(time)
        if w is not None and len(w):
            w = np.array(w, dtype=np.float64)
            if w.size == len(P):
                wc = np.add.reduceat(w, off) / np.maximum(C, 1) if len(P) else w
            elif w.size == len(C):
                wc = w
            else:
                wc = np.full(len(C), float(w.mean()))
            if np.any(wc < 0):
                raise ValueError(f"{c.GetPath()}: widths must be >= 0")
        else:
            wc = np.zeros(len(C))
        pv = UsdGeom.PrimvarsAPI(c)

        def uni(name, default):
            p = pv.GetPrimvar(name)
            v = p.Get(time) if p and p.HasValue() else None
            if v is None or len(v) != len(C):
                return np.full(len(C), default)
            return np.array(v)

        pts_all.append(P); cnt_all.append(C); wid_all.append(wc)
        age_all.append(uni(T.PRIMVAR_AGE, 0.0).astype(np.float64))
        det_all.append(uni(T.PRIMVAR_DETACHED, False).astype(bool))
        id_all.append(uni(T.PRIMVAR_ID, -1).astype(np.int64))
    sim = curves[0][1] if curves else (sims[0] if sims else None)
    if not pts_all:
        return FlameSkeletons(np.zeros((0, 3)), np.zeros(0, np.int64)), sim
    return FlameSkeletons(np.concatenate(pts_all), np.concatenate(cnt_all),
                          widths=np.concatenate(wid_all), age=np.concatenate(age_all),
                          detached=np.concatenate(det_all), ids=np.concatenate(id_all)), sim


def flame_lights(flames: FlameSkeletons, look: Look, scale: float = 1.0,
                 max_lights: int = 24) -> list[dict]:
    """Point emitters that let flames light the scene.

    Each skeleton gets light at 40 % of its arc length (the bright body of a
    flame), intensity ∝ its length d: I = scale · look.intensity · d · c_mid
    (W/sr, c_mid the middle layer colour). Lights closer than two flame
    lengths are merged (power summed) until at most ``max_lights`` remain, which
    keeps the variance of emitter sampling low.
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
    power = scale * look.intensity * d[ok]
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
    pos = np.stack([np.bincount(inv, weights=power * pos[:, c], minlength=m) for c in range(3)], 1)
    pos = pos / np.maximum(pw, 1e-30)[:, None]
    power = pw
    mid = look.layer_colors[min(1, len(look.layer_colors) - 1)]
    return [{"type": "point", "position": p.tolist(), "intensity": _rgb(mid * w)}
            for p, w in zip(pos, power)]


def build_scene(stage: Usd.Stage, time: float, resolution: tuple[int, int] = (640, 360),
                camera: str | None = None, flame_light_scale: float = 1.0,
                max_flame_lights: int = 24, flame_reader=None) -> FrameScene:
    """Translate the composed ``stage`` at time code ``time`` (see the module doc).

    ``flame_reader(stage, Usd.TimeCode)`` → (FlameSkeletons, sim prim) replaces
    :func:`read_flames` (motion blur reads flames between time samples)."""
    ensure_variant()
    fps = float(stage.GetTimeCodesPerSecond() or 24.0)
    tc = Usd.TimeCode(time)
    d: dict = {"type": "scene"}
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    n = 0
    keys: dict = {}
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):   # instanced components drawn too
        if not prim.IsA(UsdGeom.Imageable):
            continue
        img = UsdGeom.Imageable(prim)
        if img.ComputeVisibility(tc) == UsdGeom.Tokens.invisible:
            continue
        if img.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
            continue
        key = f"s{n:04d}"
        keys[str(prim.GetPath())] = key
        if prim.IsA(UsdGeom.Mesh):
            m, Pw = _mesh_shape(prim, tc, fps)
            if m is not None:
                d[key] = m
                lo = np.minimum(lo, Pw.min(0)); hi = np.maximum(hi, Pw.max(0))
                n += 1
        elif prim.IsA(UsdGeom.Sphere) or prim.IsA(UsdGeom.Cube):
            M = _mat(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(tc))
            if prim.IsA(UsdGeom.Sphere):
                r = float(UsdGeom.Sphere(prim).GetRadiusAttr().Get(tc))
                S = np.diag([r, r, r, 1.0]); typ = "sphere"
            else:
                s = float(UsdGeom.Cube(prim).GetSizeAttr().Get(tc)) * 0.5
                S = np.diag([s, s, s, 1.0]); typ = "cube"
            col = _base_color(prim, tc, 1)[0]
            d[key] = {"type": typ, "to_world": _to_world(M @ S),
                      "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": _rgb(col)}}}
            c = _xf(np.array([[-1, -1, -1], [1, 1, 1.0]]), M @ S)
            lo = np.minimum(lo, c.min(0)); hi = np.maximum(hi, c.max(0))
            n += 1
        elif prim.IsA(UsdLux.DistantLight):
            M = _mat(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(tc))
            dirn = M[:3, :3] @ np.array([0, 0, -1.0])
            d[key] = {"type": "directional", "direction": (dirn / np.linalg.norm(dirn)).tolist(),
                      "irradiance": _rgb(_light_radiance(prim, tc))}
            n += 1
        elif prim.IsA(UsdLux.SphereLight):
            M = _mat(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(tc))
            L = _light_radiance(prim, tc)
            sl = UsdLux.SphereLight(prim)
            r = float(sl.GetRadiusAttr().Get(tc) or 0.0)
            point = bool(sl.GetTreatAsPointAttr().Get(tc)) or r <= 0
            if point:
                d[key] = {"type": "point", "position": M[:3, 3].tolist(), "intensity": _rgb(L)}
            else:
                d[key] = {"type": "sphere", "center": M[:3, 3].tolist(), "radius": r,
                          "emitter": {"type": "area", "radiance": _rgb(L)}}
            n += 1
        elif prim.IsA(UsdLux.RectLight):
            M = _mat(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(tc))
            rl = UsdLux.RectLight(prim)
            w = float(rl.GetWidthAttr().Get(tc)); h = float(rl.GetHeightAttr().Get(tc))
            S = np.diag([0.5 * w, -0.5 * h, -1.0, 1.0])   # rotate 180° about X: normal → −Z
            d[key] = {"type": "rectangle", "to_world": _to_world(M @ S),
                      "emitter": {"type": "area", "radiance": _rgb(_light_radiance(prim, tc))}}
            n += 1
        elif prim.IsA(UsdLux.DomeLight):
            d[key] = {"type": "constant", "radiance": _rgb(_light_radiance(prim, tc))}
            n += 1
    flames, sim = (flame_reader or read_flames)(stage, tc)
    look = read_look(sim)
    if len(flames):
        lo = np.minimum(lo, flames.points.min(0)); hi = np.maximum(hi, flames.points.max(0))
    if not np.all(np.isfinite(lo)):
        lo, hi = -np.ones(3), np.ones(3)
    for i, L in enumerate(flame_lights(flames, look, flame_light_scale, max_flame_lights)):
        d[f"flame_light_{i:04d}"] = L
    sensor, cam_path = _camera(stage, tc, camera, resolution, (lo, hi))
    sensor["sampler"] = {"type": "independent", "sample_count": 4}
    d["sensor"] = sensor
    return FrameScene(d, flames, look, (lo, hi), cam_path,
                      {p: k for p, k in keys.items() if k in d})
