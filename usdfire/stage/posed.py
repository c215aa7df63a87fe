"""Posed surfaces: a fuel mesh as the stage poses it at any time, on fixed topology.

USD defines where a mesh is at time code t by three things, all honoured here:

* ``points`` at t (time samples interpolated linearly, as ``UsdAttribute.Get`` does);
* the local-to-world transform of the prim and every ancestor at t
  (``UsdGeom.XformCache`` / ``ComputeLocalToWorldTransform``, animated ops included);
* UsdSkel skinning, when the mesh is bound to a skeleton under a ``SkelRoot``:
  pxr's own ``UsdSkel.Cache`` / ``SkeletonQuery.ComputeSkinningTransforms`` /
  ``SkinningQuery.ComputeSkinnedPoints`` give skeleton-space points, placed in
  the world by the skeleton's local-to-world at t (the UsdSkel rule: a skinned
  prim's own transform is replaced by ``geomBindTransform``).

:func:`read_motion` samples the pose over the simulation's frame range into a
plain :class:`usdfire.model.MeshMotion` (the solvers never see ``pxr``): every
frame, :data:`SUBSAMPLES` points per frame for moving transforms and skinning
(rotations are not linear in time; at 4 samples per frame a point 1 stage unit
from a pivot turning 30 degrees per frame is within 1.3e-3 units of its arc
between samples, and exact at the samples), plus every authored ``points``
time sample inside the range (so a time-sampled mesh is reproduced exactly).

:func:`topology_problem` refuses a fuel whose face counts or indices differ
over the range: the fronts live on the topology (face, barycentric), which must
not change under them.
"""
from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from usdfire import tokens as T
from usdfire.model import MeshMotion
from usdfire.stage.problems import Problem
from usdfire.stage.query import transform_points, world_matrix

#: pose samples per frame for animated transforms and skinning (>= 1)
SUBSAMPLES = 4
#: largest motion table kept per fuel (bytes); denser sampling falls back to one sample per frame
MAX_MOTION_BYTES = 1 << 30


def transform_animated(prim: Usd.Prim) -> bool:
    """True when the prim's or any ancestor's transform may change over time."""
    p = prim
    while p and not p.IsPseudoRoot():
        if p.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(p).TransformMightBeTimeVarying():
            return True
        p = p.GetParent()
    return False


class _Skin:
    """The UsdSkel queries of one skinned mesh (None-able: see :func:`skin_of`)."""

    def __init__(self, skel_query, skinning_query, skeleton: Usd.Prim):
        self.skel_query = skel_query
        self.skinning_query = skinning_query
        self.skeleton = skeleton

    def world_points(self, points, code: float) -> np.ndarray:
        tc = Usd.TimeCode(float(code))
        xforms = self.skel_query.ComputeSkinningTransforms(tc)
        from pxr import Vt

        pts = Vt.Vec3fArray(points)
        if not self.skinning_query.ComputeSkinnedPoints(xforms, pts, tc):
            raise ValueError(f"{self.skinning_query.GetPrim().GetPath()}: UsdSkel could not skin "
                             f"the points at time {code:g}")
        return transform_points(world_matrix(self.skeleton, tc), np.asarray(pts, dtype=np.float64))


def skin_of(prim: Usd.Prim) -> _Skin | None:
    """UsdSkel queries when ``prim`` is skinned (bound to a skeleton with joint
    influences under a SkelRoot), else None (UsdSkel does not skin it either)."""
    if not prim.HasAPI(UsdSkel.BindingAPI):
        return None
    root = UsdSkel.Root.Find(prim)
    skel = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
    if not root or not skel:
        return None
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    skel_query = cache.GetSkelQuery(skel)
    skinning_query = cache.GetSkinningQuery(prim)
    if not skel_query or not skinning_query or not skinning_query.HasJointInfluences():
        return None
    return _Skin(skel_query, skinning_query, skel.GetPrim())


def motion_kind(prim: Usd.Prim) -> str:
    """One of :data:`usdfire.model.MOTION_KINDS` for a fuel mesh prim."""
    if skin_of(prim) is not None:
        return "skinned"
    if UsdGeom.Mesh(prim).GetPointsAttr().ValueMightBeTimeVarying():
        return "deforming"
    return "transformed" if transform_animated(prim) else "static"


def local_points(prim: Usd.Prim, code: float) -> np.ndarray:
    """(V, 3) authored ``points`` at ``code`` (interpolated between samples by USD)."""
    pts = UsdGeom.Mesh(prim).GetPointsAttr().Get(Usd.TimeCode(float(code)))
    return np.asarray(pts if pts is not None else [], dtype=np.float64).reshape(-1, 3)


def posed_points(prim: Usd.Prim, code: float, skin: _Skin | None = None) -> np.ndarray:
    """(V, 3) world-space points of a mesh at ``code`` as USD poses it (skinning included)."""
    if skin is None:
        skin = skin_of(prim)
    if skin is not None:
        pts = UsdGeom.Mesh(prim).GetPointsAttr().Get(Usd.TimeCode(float(code)))
        return skin.world_points(pts, code)
    return transform_points(world_matrix(prim, code), local_points(prim, code))


def sample_codes(prim: Usd.Prim, kind: str, start: float, end: float, vertices: int) -> np.ndarray:
    """Time codes the pose is sampled at over [start, end] (see the module doc)."""
    frames = start + np.arange(int(np.floor(end - start + 1e-9)) + 1, dtype=np.float64)
    sub = SUBSAMPLES if kind in ("transformed", "skinned") or transform_animated(prim) else 1
    if sub > 1 and frames.size * sub * vertices * 24 > MAX_MOTION_BYTES:
        sub = 1
    codes = (frames[:-1, None] + np.arange(sub)[None, :] / sub).ravel() if frames.size > 1 else frames
    codes = np.r_[codes, frames[-1:]]
    authored = [t for t in UsdGeom.Mesh(prim).GetPointsAttr().GetTimeSamples() if start < t < end]
    return np.unique(np.r_[codes, np.asarray(authored, dtype=np.float64)])


def read_motion(prim: Usd.Prim, start: float, end: float, fps: float) -> MeshMotion | None:
    """The posed surface of a fuel mesh over [start, end] (time codes), or None when static.

    Times are seconds since ``start`` (the simulation's clock, :class:`usdfire.model.FrameClock`).
    """
    kind = motion_kind(prim)
    if kind == "static":
        return None
    skin = skin_of(prim) if kind == "skinned" else None
    n = len(local_points(prim, start))
    codes = sample_codes(prim, kind, start, end, n)
    pts = np.empty((codes.size, n, 3))
    for k, c in enumerate(codes):
        p = posed_points(prim, c, skin)
        if p.shape != (n, 3):
            raise ValueError(f"{prim.GetPath()}: points has {len(p)} values at time {c:g} "
                             f"but {n} at the start ({start:g}); a fuel's topology must not change")
        pts[k] = p
    return MeshMotion(kind=kind, times=(codes - start) / float(fps), points=pts)


def topology_problem(prim: Usd.Prim, start: float, end: float) -> tuple[str, str] | None:
    """(attribute, message) when the mesh's face counts, indices or point count change
    inside [start, end] (time codes); None when the topology is fixed."""
    mesh = UsdGeom.Mesh(prim)
    for attr in (mesh.GetFaceVertexCountsAttr(), mesh.GetFaceVertexIndicesAttr()):
        samples = [t for t in attr.GetTimeSamples() if t <= end]
        if len(samples) < 2 and not (samples and samples[0] > start):
            continue
        ref = np.asarray(attr.Get(Usd.TimeCode(start)))
        for t in samples:
            if t <= start:
                continue
            val = np.asarray(attr.Get(Usd.TimeCode(t)))
            if val.shape != ref.shape or not np.array_equal(val, ref):
                return attr.GetName(), (
                    f"changes at frame {t:g} (the first frame differing from the start, {start:g}); "
                    "fronts live on the mesh's faces, so a fuel's topology must stay fixed over "
                    "the run: bake a fixed-topology mesh or split the shot at that frame")
    pts = mesh.GetPointsAttr()
    n0 = len(pts.Get(Usd.TimeCode(start)) or [])
    for t in pts.GetTimeSamples():
        if start < t <= end and len(pts.Get(Usd.TimeCode(t)) or []) != n0:
            return pts.GetName(), (f"has {len(pts.Get(Usd.TimeCode(t)))} points at frame {t:g} "
                                   f"but {n0} at the start ({start:g}); a fuel's topology must "
                                   "stay fixed over the run")
    return None
