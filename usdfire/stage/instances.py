"""Instanced geometry for the renderer: one prototype read once, one matrix per copy.

A layout of a few hundred instanced props would be millions of triangles once
every copy is expanded (and each copy subdivided); a renderer that supports
instancing keeps one copy of each prototype. Here:

* a **native instance** (a prim with ``instanceable = true``, seen by
  :func:`usdfire.stage.render_read.read_prims` as an instance root) becomes one
  :class:`~usdfire.render_model.InstanceGroup` per prototype
  (``prim.GetPrototype()``): the prototype's meshes and shapes in its own space,
  plus the instance root's world matrix for every copy;
* a **UsdGeom.PointInstancer** becomes one group per prototype target, with the
  matrices of ``ComputeInstanceTransformsAtTime`` (prototype root transform
  included, ``mask``/``invisibleIds`` applied) times the instancer's world
  matrix. Prims below a PointInstancer are drawn only as its prototypes, as
  UsdImaging does.

A fuel that the fire layer de-instanced (``instanceable = false``, see
:mod:`usdfire.stage.instancing`) is no longer an instance: it is read as the
plain prims it then is, with its ignition times, and every other copy stays
instanced. Instances nested inside a prototype are expanded into it (read once
per outer prototype). Lights inside a prototype are read per copy through the
instance proxies (a light's normalization needs its world size).

:func:`geometry_counts` counts what a frame would hold (unique triangles,
copies) without building it, for the render preflight.
"""
from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from usdfire.render_model import InstanceGroup
from usdfire.stage.lights import is_light
from usdfire.stage.query import world_matrix


def _drawn_below(prim, root, tc) -> bool:
    """Visible and not guide/proxy, judged from ``prim`` up to (not including) ``root``."""
    p = prim
    while p and p != root:
        img = UsdGeom.Imageable(p)
        if img:
            vis = img.GetVisibilityAttr().Get(tc)
            if vis == UsdGeom.Tokens.invisible:
                return False
            purpose = img.GetPurposeAttr().Get()
            if purpose in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                return False
        p = p.GetParent()
    return True


def prototype_prims(root, tc, read_item) -> tuple[list, list]:
    """([(path, record)], [relative light paths]) of the drawable prims below ``root``
    (a prototype root), each record's ``to_world`` relative to ``root``."""
    inv = np.linalg.inv(world_matrix(root, tc)) \
        if root.IsA(UsdGeom.Xformable) else np.eye(4)
    prims, lights = [], []
    it = iter(Usd.PrimRange(root, Usd.TraverseInstanceProxies()))
    for prim in it:
        if not prim.IsA(UsdGeom.Imageable):
            continue
        if prim != root and not _drawn_below(prim, root, tc):
            it.PruneChildren()
            continue
        if is_light(prim):
            lights.append(prim.GetPath().MakeRelativePath(root.GetPath()))
            continue
        item = read_item(prim, tc)
        if item is None or not hasattr(item, "to_world"):
            continue
        item.to_world = inv @ item.to_world
        prims.append((str(prim.GetPath()), item))
    return prims, lights


class InstanceReader:
    """Collects the groups of one frame; :meth:`native` and :meth:`point_instancer`
    add copies, :attr:`groups` is the result (one per prototype), :attr:`lights`
    the lights found inside prototypes, read per copy."""

    def __init__(self, tc, read_item, read_light):
        self.tc = tc
        self.read_item = read_item
        self.read_light = read_light
        self._by_key: dict[str, InstanceGroup] = {}
        self._lights: dict[str, list] = {}
        self.lights: list = []

    @property
    def groups(self) -> list[InstanceGroup]:
        return [g for g in self._by_key.values() if g.prims and len(g.transforms)]

    def _group(self, root) -> InstanceGroup:
        key = str(root.GetPath())
        g = self._by_key.get(key)
        if g is None:
            prims, lights = prototype_prims(root, self.tc, self.read_item)
            g = self._by_key[key] = InstanceGroup(key, prims, np.zeros((0, 4, 4)), [])
            self._lights[key] = lights
        return g

    def _add(self, g: InstanceGroup, M: np.ndarray, names: list[str]) -> None:
        M = np.asarray(M, dtype=np.float64).reshape(-1, 4, 4)
        g.transforms = np.concatenate([g.transforms, M]) if len(g.transforms) else M
        g.instances.extend(names)

    def native(self, prim) -> None:
        """An instance root: its prototype's group gets this copy."""
        proto = prim.GetPrototype()
        if not proto:
            return
        g = self._group(proto)
        self._add(g, world_matrix(prim, self.tc), [str(prim.GetPath())])
        for rel in self._lights.get(g.key, []):
            proxy = prim.GetStage().GetPrimAtPath(prim.GetPath().AppendPath(rel))
            if proxy:
                lt = self.read_light(proxy, self.tc)
                if lt is not None:
                    self.lights.append((str(proxy.GetPath()), lt))

    def point_instancer(self, prim) -> None:
        """A PointInstancer: one group per prototype target with its copies' matrices."""
        pi = UsdGeom.PointInstancer(prim)
        targets = pi.GetPrototypesRel().GetTargets()
        idx = pi.GetProtoIndicesAttr().Get(self.tc)
        if not targets or idx is None or len(idx) == 0:
            return
        xf = pi.ComputeInstanceTransformsAtTime(self.tc, self.tc)
        if xf is None or len(xf) != len(idx):
            raise ValueError(f"{prim.GetPath()}: PointInstancer transforms could not be computed at "
                             f"{self.tc} (protoIndices has {len(idx)} entries; check positions/orientations/scales)")
        idx = np.asarray(idx, dtype=np.int64)
        if np.any(idx < 0) or np.any(idx >= len(targets)):
            raise ValueError(f"{prim.GetPath()}.protoIndices: values must be in [0, {len(targets) - 1}], "
                             f"got {int(idx.min())}..{int(idx.max())}")
        mask = np.asarray(pi.ComputeMaskAtTime(self.tc) or [True] * len(idx), dtype=bool)
        W = world_matrix(prim, self.tc)
        local = np.array(xf, dtype=np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)   # row → column vectors
        world = W[None] @ local
        stage = prim.GetStage()
        for j, target in enumerate(targets):
            sel = np.nonzero((idx == j) & mask)[0]
            root = stage.GetPrimAtPath(target)
            if not root or sel.size == 0:
                continue
            g = self._group(root)
            self._add(g, world[sel], [f"{prim.GetPath()}[{i}]" for i in sel])


def _mesh_triangles(prim, tc) -> tuple[int, bool] | None:
    """(cage triangles, subdivided) of a mesh prim; None when it has no faces."""
    mesh = UsdGeom.Mesh(prim)
    c = mesh.GetFaceVertexCountsAttr().Get(tc)
    if c is None or len(c) == 0:
        return None
    smooth = str(mesh.GetSubdivisionSchemeAttr().Get() or "catmullClark") in ("catmullClark", "loop")
    return int(np.maximum(np.asarray(c) - 2, 0).sum()), smooth


def geometry_counts(stage, time: float) -> dict:
    """What a frame's geometry would hold, counted without building it:
    ``{"meshes": [(cage triangles, subdivided)] of each unique mesh, "copies":
    instance copies, "expanded_triangles": cage triangles were every copy expanded}``."""
    tc = Usd.TimeCode(float(time))
    meshes, copies, expanded = [], 0, 0
    proto_tris: dict[str, int] = {}

    def below(root) -> int:
        found = [m for m in (_mesh_triangles(p, tc) for p in Usd.PrimRange(root, Usd.TraverseInstanceProxies())
                             if p.IsA(UsdGeom.Mesh)) if m]
        meshes.extend(found)
        return sum(t for t, _ in found)

    it = iter(Usd.PrimRange(stage.GetPseudoRoot()))
    for prim in it:
        if prim.IsInstance():
            key = str(prim.GetPrototype().GetPath())
            if key not in proto_tris:
                proto_tris[key] = below(prim.GetPrototype())
            copies += 1
            expanded += proto_tris[key]
            it.PruneChildren()
        elif prim.IsA(UsdGeom.PointInstancer):
            pi = UsdGeom.PointInstancer(prim)
            idx = np.asarray(pi.GetProtoIndicesAttr().Get(tc) or [], dtype=np.int64)
            for j, target in enumerate(pi.GetPrototypesRel().GetTargets()):
                root = stage.GetPrimAtPath(target)
                key = str(target)
                if key not in proto_tris and root:
                    proto_tris[key] = below(root)
                n = int((idx == j).sum())
                copies += n
                expanded += n * proto_tris.get(key, 0)
            it.PruneChildren()
        elif prim.IsA(UsdGeom.Mesh):
            m = _mesh_triangles(prim, tc)
            if m:
                meshes.append(m)
                expanded += m[0]
    return {"meshes": meshes, "copies": copies, "expanded_triangles": int(expanded)}
