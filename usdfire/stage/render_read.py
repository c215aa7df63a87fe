"""The renderer's reader: a composed stage at a time code → the plain records of
:mod:`usdfire.render_model`. ``render/`` turns those into Mitsuba objects and
never touches ``pxr``; this module is the only place that reads a stage for it.

What is read (world transforms at the time code, column-vector 4×4 matrices):

* every visible, non-guide/proxy ``Imageable`` (instance proxies included):
  ``Mesh`` (fan-triangulated, ``leftHanded`` flipped, base colour of its
  material, ``primvars:fire:ignitionTime`` and ``fire:fuel:burnDuration``,
  subdivision scheme), ``Sphere``/``Cube``, and the UsdLux lights as the schema
  defines them (:mod:`usdfire.stage.lights`); native instances and
  PointInstancers as one group per prototype (:mod:`usdfire.stage.instances`);
* the stage's ``metersPerUnit`` and the camera's linear exposure;
* the camera (named, else the first on the stage; none: the renderer frames
  the bounds) with fov_x = 2 atan(H / 2f), H = horizontalAperture and f =
  focalLength in mm;
* the ``Flames`` BasisCurves of each ``FireSimulation`` prim (fallback: any
  BasisCurves whose path ends in ``/Flames``) and the sim's ``fire:look:*``;
* the bracketing time samples of the flames' points (motion blur);
* the simulated volumes (``Smoke``, ``Burn/<fuel>``, ``Particles``) with their
  VDB grids, and the .vdb files a frame range names that are missing;
* the stage's frame range.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdLux, UsdVol

import usdfire  # noqa: F401  (registers the usdFire schema plug-in when available)
from usdfire import tokens as T
from usdfire.fields.triangulate import triangulate
from usdfire.render_model import (BurnData, CameraData, FlameSkeletons, LightData, MeshData, ParticleData,
                                  RenderFrame, ShapeData, SmokeData, VolumeFrame)
from usdfire.stage.instances import InstanceReader
from usdfire.stage.lights import read_light as read_usd_light
from usdfire.stage.materials import read_surface_color
from usdfire.stage.naming import source_of
from usdfire.stage.normals import read_arrival_lattice, read_corner_normals
from usdfire.stage.query import simulation_prims, transform_points, world_matrix
from usdfire.stage.look import read_look
from usdfire.stage.vdb import read_vdb


# --------------------------------------------------------------------------- opening
def frame_range(stage) -> tuple[float, float]:
    """(startTimeCode, endTimeCode) of the stage."""
    return stage.GetStartTimeCode(), stage.GetEndTimeCode()


def up_axis(stage) -> str:
    """"Y" or "Z"."""
    return str(UsdGeom.GetStageUpAxis(stage))


def stage_units(stage) -> float:
    """The stage's metersPerUnit (USD's fallback 0.01 when unauthored)."""
    return float(UsdGeom.GetStageMetersPerUnit(stage))


# --------------------------------------------------------------------------- helpers
def _mat(m) -> np.ndarray:
    """USD row-vector matrix → numpy column-vector 4×4."""
    return np.array(m, dtype=np.float64).T


def _scope(prim) -> str:
    return prim.GetStage().GetRootLayer().identifier


# --------------------------------------------------------------------------- camera
def read_camera(stage, time: float, camera: str | None = None) -> CameraData | None:
    """The camera at ``camera`` (``ValueError`` if it is not one), else the first
    camera on the stage, else None."""
    tc = Usd.TimeCode(time)
    if camera:
        prim = stage.GetPrimAtPath(camera)
        if not prim or not prim.IsA(UsdGeom.Camera):
            raise ValueError(f"{camera}: not a UsdGeom.Camera on the stage")
    else:
        prim = next((p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)), None)
    if prim is None:
        return None
    cam = UsdGeom.Camera(prim).GetCamera(tc)
    f = float(cam.focalLength)
    H = float(cam.horizontalAperture)
    if f <= 0 or H <= 0:
        raise ValueError(f"{prim.GetPath()}: focalLength {f} and horizontalAperture {H} must be > 0")
    rng = cam.clippingRange
    return CameraData(str(prim.GetPath()), math.degrees(2.0 * math.atan(0.5 * H / f)),
                      float(max(rng.min, 1e-5)), float(rng.max), _mat(cam.transform))


# --------------------------------------------------------------------------- geometry and lights
def read_mesh(prim, tc) -> MeshData | None:
    """A mesh prim at ``tc``; None when it has no points or faces."""
    mesh = UsdGeom.Mesh(prim)
    pts = mesh.GetPointsAttr().Get(tc)
    counts = mesh.GetFaceVertexCountsAttr().Get(tc)
    idx = mesh.GetFaceVertexIndicesAttr().Get(tc)
    if pts is None or counts is None or idx is None or len(pts) == 0:
        return None
    P = np.array(pts, dtype=np.float64)
    tris = triangulate(np.array(counts), np.array(idx))
    if tris.size == 0:
        return None
    left = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    if left:
        tris = tris[:, [0, 2, 1]]
    M = world_matrix(prim, tc)
    from usdfire.stage.posed import posed_points, skin_of

    skin = skin_of(prim)
    if skin is not None:              # UsdSkel poses it: world-space skinned points
        P, M = posed_points(prim, tc.GetValue() if not tc.IsDefault() else 0.0, skin), np.eye(4)
    color = read_surface_color(prim, tc, len(P), np.asarray(idx))
    out = MeshData(str(prim.GetPath()), P, tris, M, color, _scope(prim),
                   scheme=str(mesh.GetSubdivisionSchemeAttr().Get() or "catmullClark"))
    ig = UsdGeom.PrimvarsAPI(prim).GetPrimvar(T.PRIMVAR_IGNITION_TIME)
    if ig and ig.HasValue():
        vals = np.array(ig.Get(tc), dtype=np.float64)
        if vals.shape != (len(P),):
            raise ValueError(f"{prim.GetPath()}: {T.PRIMVAR_IGNITION_TIME} has {vals.size} "
                             f"values for {len(P)} points (vertex interpolation expected)")
        dur_attr = prim.GetAttribute(T.FUEL_BURN_DURATION)
        dur = float(dur_attr.Get()) if dur_attr and dur_attr.HasValue() else 4.0
        if not dur > 0:
            raise ValueError(f"{prim.GetPath()}: {T.FUEL_BURN_DURATION} must be > 0, got {dur}")
        out.ignition, out.burn_duration = vals, dur
    out.corner_normals = read_corner_normals(prim, tc, np.array(counts), np.array(idx), left)
    out.ignition_lattice = read_arrival_lattice(prim, tc, len(tris))
    return out


def read_shape(prim, tc) -> ShapeData:
    """A Sphere or Cube gprim; to_world includes its radius or half size."""
    M = world_matrix(prim, tc)
    if prim.IsA(UsdGeom.Sphere):
        r = float(UsdGeom.Sphere(prim).GetRadiusAttr().Get(tc))
        S = np.diag([r, r, r, 1.0]); kind = "sphere"
    else:
        s = float(UsdGeom.Cube(prim).GetSizeAttr().Get(tc)) * 0.5
        S = np.diag([s, s, s, 1.0]); kind = "cube"
    return ShapeData(str(prim.GetPath()), kind, M @ S, read_surface_color(prim, tc, 1), _scope(prim))


def read_light(prim, tc) -> LightData | None:
    """A UsdLux light as the schema defines it (:func:`usdfire.stage.lights.read_light`);
    None for other prims."""
    return read_usd_light(prim, tc, up_axis(prim.GetStage()))


def _read_item(prim, tc):
    if prim.IsA(UsdGeom.Mesh):
        return read_mesh(prim, tc)
    if prim.IsA(UsdGeom.Sphere) or prim.IsA(UsdGeom.Cube):
        return read_shape(prim, tc)
    return read_light(prim, tc)


def read_prims(stage, time: float, instances: InstanceReader | None = None) -> list:
    """[(path, MeshData | ShapeData | LightData | None)] of every visible, non-guide
    Imageable in traversal order. Native instances and PointInstancers go into
    ``instances`` (:mod:`usdfire.stage.instances`: one group per prototype);
    without one they are expanded (instance proxies read as plain prims)."""
    tc = Usd.TimeCode(time)
    out = []
    pred = Usd.TraverseInstanceProxies() if instances is None else Usd.PrimDefaultPredicate
    it = iter(Usd.PrimRange(stage.GetPseudoRoot(), pred))
    for prim in it:
        if not prim.IsA(UsdGeom.Imageable):
            continue
        img = UsdGeom.Imageable(prim)
        if img.ComputeVisibility(tc) == UsdGeom.Tokens.invisible or \
                img.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
            it.PruneChildren()
            continue
        if instances is not None and prim.IsInstance():
            instances.native(prim)
            continue
        if prim.IsA(UsdGeom.PointInstancer):
            it.PruneChildren()          # below an instancer: its prototypes only
            if instances is not None:
                instances.point_instancer(prim)
                continue
        out.append((str(prim.GetPath()), _read_item(prim, tc)))
    if instances is not None:
        out.extend(instances.lights)
    return out


# --------------------------------------------------------------------------- flames
def _flame_curves(stage) -> tuple[list, list]:
    sims = simulation_prims(stage)
    curves = []
    for s in sims:
        c = s.GetChild(T.OUT_FLAMES)
        if c and c.IsA(UsdGeom.BasisCurves):
            curves.append((c, s))
    if not curves:
        curves = [(p, p.GetParent()) for p in stage.Traverse()
                  if p.IsA(UsdGeom.BasisCurves) and str(p.GetPath()).endswith("/" + T.OUT_FLAMES)]
    return curves, sims


def sim_path(stage) -> str:
    """Path of the sim prim the flames belong to: the first FireSimulation with a
    ``Flames`` child, else the parent of a ``.../Flames`` curve, else the first
    FireSimulation; "" when none."""
    curves, sims = _flame_curves(stage)
    sim = curves[0][1] if curves else (sims[0] if sims else None)
    return str(sim.GetPath()) if sim else ""


def read_flames(stage, time: float) -> tuple[FlameSkeletons, str]:
    """All flame skeletons (world space) at ``time`` and the path of the sim prim
    they belong to ("" when none)."""
    tc = Usd.TimeCode(float(time))
    curves, sims = _flame_curves(stage)
    pts_all, cnt_all, wid_all, age_all, det_all, id_all = [], [], [], [], [], []
    for c, _ in curves:
        bc = UsdGeom.BasisCurves(c)
        pts = bc.GetPointsAttr().Get(tc)
        cnt = bc.GetCurveVertexCountsAttr().Get(tc)
        if pts is None or cnt is None or len(cnt) == 0:
            continue
        P = np.array(pts, dtype=np.float64).reshape(-1, 3)
        C = np.array(cnt, dtype=np.int64)
        if C.sum() != len(P):
            raise ValueError(f"{c.GetPath()}: curveVertexCounts sums to {C.sum()} but points has "
                             f"{len(P)} entries at time {tc}")
        P = transform_points(world_matrix(c, tc), P)
        off = np.concatenate([[0], np.cumsum(C)[:-1]])
        w = bc.GetWidthsAttr().Get(tc)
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
            v = p.Get(tc) if p and p.HasValue() else None
            if v is None or len(v) != len(C):
                return np.full(len(C), default)
            return np.array(v)

        pts_all.append(P); cnt_all.append(C); wid_all.append(wc)
        age_all.append(uni(T.PRIMVAR_AGE, 0.0).astype(np.float64))
        det_all.append(uni(T.PRIMVAR_DETACHED, False).astype(bool))
        id_all.append(uni(T.PRIMVAR_ID, -1).astype(np.int64))
    sim = curves[0][1] if curves else (sims[0] if sims else None)
    path = str(sim.GetPath()) if sim else ""
    if not pts_all:
        return FlameSkeletons(np.zeros((0, 3)), np.zeros(0, np.int64)), path
    return FlameSkeletons(np.concatenate(pts_all), np.concatenate(cnt_all), widths=np.concatenate(wid_all),
                       age=np.concatenate(age_all), detached=np.concatenate(det_all),
                       ids=np.concatenate(id_all)), path


def flame_bracket(stage, time: float) -> tuple[float, float] | None:
    """(lo, hi) time samples of the flames' points around ``time`` with lo < time < hi,
    or None (no samples, or ``time`` on a sample or outside them)."""
    t = float(time)
    path = sim_path(stage)
    sim = stage.GetPrimAtPath(path) if path else None
    prim = sim.GetChild(T.OUT_FLAMES) if sim else None
    if not prim or not prim.IsA(UsdGeom.BasisCurves):
        return None
    bracket = UsdGeom.BasisCurves(prim).GetPointsAttr().GetBracketingTimeSamples(t)
    if len(bracket) != 2:                      # () when the points have no time samples
        return None
    lo, hi = bracket
    if hi <= lo or t in (lo, hi):
        return None
    return float(lo), float(hi)


def read_frame(stage, time: float, camera: str | None = None, with_flames: bool = True,
               expand_instances: bool = False) -> RenderFrame:
    """The :class:`RenderFrame` at time code ``time``; ``with_flames=False`` leaves
    ``flames`` None for a caller that reads them itself (motion blur blends two
    samples); ``expand_instances``: every instance copy as plain prims (a
    benchmark's baseline). Errors name the prim and attribute (``ValueError``)."""
    fps = float(stage.GetTimeCodesPerSecond() or 24.0)
    inst = InstanceReader(Usd.TimeCode(float(time)), _read_item, read_light)
    prims = read_prims(stage, time, None if expand_instances else inst)
    if with_flames:
        flames, path = read_flames(stage, time)
    else:
        flames, path = None, sim_path(stage)
    look = read_look(stage.GetPrimAtPath(path) if path else None)
    cam = read_camera(stage, time, camera)
    return RenderFrame(float(time), fps, up_axis(stage), prims, flames, look, cam, path,
                       meters_per_unit=stage_units(stage),
                       instances=inst.groups, exposure_scale=camera_exposure(stage, cam, time))


def camera_exposure(stage, cam: CameraData | None, time: float) -> float:
    """The camera's linear exposure scale (``UsdGeom.Camera.ComputeLinearExposureScale``:
    2^exposure · exposure:time · ISO/100 / fStop² · responsivity, 1 with the fallbacks);
    1 without a camera."""
    if cam is None:
        return 1.0
    scale = float(UsdGeom.Camera(stage.GetPrimAtPath(cam.path)).ComputeLinearExposureScale(Usd.TimeCode(time)))
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"{cam.path}: the camera's exposure attributes give a linear exposure of {scale} "
                         "(exposure, exposure:time, exposure:iso, exposure:fStop, exposure:responsivity)")
    return scale


# --------------------------------------------------------------------------- volumes
def _field_grid(volume, name: str, time):
    path = volume.GetFieldPath(name)
    if not path:
        return None
    field = UsdVol.OpenVDBAsset(volume.GetPrim().GetStage().GetPrimAtPath(path))
    asset = field.GetFilePathAttr().Get(time)
    if asset is None or not asset.resolvedPath:
        where = "" if asset is None else f" (file {asset.path!r} is missing)"
        raise ValueError(f"{path}.filePath: does not resolve at time {time}{where}")
    grid_name = field.GetFieldNameAttr().Get() or name
    grids = read_vdb(asset.resolvedPath)
    if grid_name not in grids:
        raise ValueError(f"{path}.fieldName: grid {grid_name!r} not in {asset.resolvedPath}")
    return grids[grid_name]


def _combustible(burn) -> bool:
    """``fire:fuel:combustible`` of the fuel a ``Burn/<name>`` volume came from (its
    ``fire:source`` relationship); True when it has none."""
    fuel = source_of(burn)
    if fuel is None or not fuel.HasAPI(T.FIRE_FUEL_API):
        return True
    attr = fuel.GetAttribute(T.FUEL_COMBUSTIBLE)
    return bool(attr.Get()) if attr else True


def read_smoke(stage, time: float) -> list[SmokeData]:
    """Every ``<sim>/Smoke`` volume with both its density and temperature fields."""
    out = []
    t = Usd.TimeCode(float(time))
    for sim in simulation_prims(stage):
        prim = sim.GetChild(T.OUT_SMOKE)
        if not prim or not prim.IsA(UsdVol.Volume):
            continue
        vol = UsdVol.Volume(prim)
        density, temperature = _field_grid(vol, "density", t), _field_grid(vol, "temperature", t)
        if density is None or temperature is None:
            continue
        out.append(SmokeData(str(prim.GetPath()), density, temperature,
                             read_look(sim, validate=False).exposure))
    return out


def read_voxel(stage, time: float) -> list:
    """Per sim, its ``Burn/<fuel>`` volumes (BurnData) then its ``Particles`` (ParticleData)."""
    out = []
    t = Usd.TimeCode(float(time))
    for sim in simulation_prims(stage):
        burn = sim.GetChild(T.OUT_BURN)
        for prim in (burn.GetChildren() if burn else []):
            if not prim.IsA(UsdVol.Volume):
                continue
            g = _field_grid(UsdVol.Volume(prim), "density", t)
            if g is None:
                continue
            out.append(BurnData(str(prim.GetPath()), g, _combustible(prim)))
        parts = sim.GetChild(T.OUT_PARTICLES)
        if not parts or not parts.IsA(UsdGeom.Points):
            continue
        pts = np.asarray(UsdGeom.Points(parts).GetPointsAttr().Get(t) or [], dtype=np.float64)
        if len(pts) == 0:
            continue
        widths = np.asarray(UsdGeom.Points(parts).GetWidthsAttr().Get(t), dtype=np.float64)
        temp = np.asarray(UsdGeom.PrimvarsAPI(parts).GetPrimvar("fire:temperature").Get(t), dtype=np.float64)
        out.append(ParticleData(str(parts.GetPath()), pts, widths, temp,
                                read_look(sim, validate=False).intensity))
    return out


def read_volumes(stage, time: float) -> VolumeFrame:
    """The simulated volumes of the frame at ``time``."""
    return VolumeFrame(up_axis(stage), read_smoke(stage, time), read_voxel(stage, time), stage_units(stage))


def missing_vdb_files(stage, first: float, last: float) -> list[str]:
    """``<field prim>.filePath @ frame: file`` for every .vdb a simulated volume names in
    [first, last] that does not exist (e.g. a deleted ``fire_vdb/`` folder)."""
    out = []
    for sim in simulation_prims(stage):
        for prim in Usd.PrimRange(sim):
            if not prim.IsA(UsdVol.OpenVDBAsset):
                continue
            attr = UsdVol.OpenVDBAsset(prim).GetFilePathAttr()
            samples = attr.GetTimeSamples()
            # the sample held at ``first`` (a static grid is written once, before the range) and every one in it
            times = sorted({float(first), *[t for t in samples if first <= t <= last]}) if samples \
                else [Usd.TimeCode.Default()]
            for t in times:
                asset = attr.Get(t)
                if asset is None or not asset.path:
                    continue
                if not asset.resolvedPath or not Path(asset.resolvedPath).is_file():
                    layer = attr.GetPropertyStack(t)[0].layer if attr.GetPropertyStack(t) else None
                    where = Sdf.ComputeAssetPathRelativeToLayer(layer, asset.path) if layer else asset.path
                    frame = "default" if isinstance(t, Usd.TimeCode) else f"{t:g}"
                    out.append(f"{prim.GetPath()}.filePath @ {frame}: {where}")
    return out
