"""What the fire setup points at: missing targets, seeds far from their target, subsets.

:mod:`usdfire.stage.validate` calls these for the relationships of the fire
setup (``fire:fuels``, ``fire:ignitions``, ``fire:winds``, an ignition's
``fire:target``, a volume's ``field:*``):

* :func:`missing_target` — a target that does not exist is named, with the
  closest existing prim path when one is close (``difflib``): a typo in a path
  is the usual cause;
* :func:`seed_problems` — an ignition seed farther from its target than
  :data:`SEED_FAR_FACTOR` times the target's size is a warning naming both
  distances in metres: seeds are projected onto the nearest point of the
  target, so a seed authored in the wrong unit (centimetres on a metre stage)
  still ignites somewhere, just not where it was meant to;
* :func:`subset_fuel_problem` — a ``GeomSubset`` is not a fuel (its faces are
  not a mesh of their own); the per-vertex ``primvars:fire:fuelDensity`` on its
  mesh is the way to burn part of a mesh.
"""
from __future__ import annotations

import difflib
import math

import numpy as np
from pxr import Usd, UsdGeom

from usdfire import tokens as T
from usdfire.stage.problems import Problem

#: a seed farther than this many times its target's size (the diagonal of its world
#: bounding box) from that box is a warning; a cm/m slip gives a factor near 100
SEED_FAR_FACTOR = 4.0
#: how alike a missing path and an existing one must be to be suggested (difflib ratio)
CLOSE_MATCH_CUTOFF = 0.75


def _all_paths(stage: Usd.Stage) -> list[str]:
    return [str(p.GetPath()) for p in stage.Traverse(Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate))]


def close_match(stage: Usd.Stage, path: str) -> str | None:
    """The existing prim path most like ``path`` (siblings first), or None."""
    path = str(path)
    parent = path.rsplit("/", 1)[0] or "/"
    prim = stage.GetPrimAtPath(parent) if parent.startswith("/") else None
    if prim:
        siblings = [str(c.GetPath()) for c in prim.GetAllChildren()]
        found = difflib.get_close_matches(path, siblings, n=1, cutoff=CLOSE_MATCH_CUTOFF)
        if found:
            return found[0]
    found = difflib.get_close_matches(path, _all_paths(stage), n=1, cutoff=CLOSE_MATCH_CUTOFF)
    return found[0] if found else None


def missing_prim(stage: Usd.Stage, path) -> str:
    """Why there is no prim at ``path``: inside a payload that is not loaded (with the
    call that loads it), or not there at all (with a close match when one exists)."""
    path = str(path)
    prim = Usd.Prim()
    anc = path
    while not prim and anc.count("/") > 1:       # the deepest ancestor on the stage
        anc = anc.rsplit("/", 1)[0]
        prim = stage.GetPrimAtPath(anc)
    root = _payload_root(prim) if prim else None
    if root:
        return _not_loaded(path, root)
    guess = close_match(stage, path)
    return f"{path} does not exist" + (f"; did you mean {guess}?" if guess else "")


def _payload_root(prim: Usd.Prim) -> str | None:
    """The unloaded payload ``prim`` lies in (None when it is loaded)."""
    if prim.IsLoaded():
        return None
    while prim and not prim.HasAuthoredPayloads():
        prim = prim.GetParent()
    return str(prim.GetPath()) if prim else None


def _not_loaded(path: str, root: str) -> str:
    return (f"{path} is inside the payload of {root}, which is not loaded: load it first "
            f"(stage.Load({root!r}), or open the stage with Usd.Stage.LoadAll)")


def unloaded_problem(prim: Usd.Prim) -> Problem | None:
    """A fuel inside a payload that is not loaded (a stage opened with ``LoadNone``): only
    the fire layer's opinions are there, so every other answer about it would mislead."""
    root = _payload_root(prim)
    if root is None:
        return None
    return Problem(str(prim.GetPath()), "", "the fuel " + _not_loaded(str(prim.GetPath()), root))


def missing_target(stage: Usd.Stage, target) -> str:
    """"target <path> does not exist" and, when one is close, "; did you mean <path>?"
    (or that it is inside a payload that is not loaded)."""
    return f"target {missing_prim(stage, target)}"


def _world_box(prim: Usd.Prim) -> tuple[np.ndarray, np.ndarray] | None:
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_, UsdGeom.Tokens.render,
                                                       UsdGeom.Tokens.proxy], useExtentsHint=False)
    try:
        box = cache.ComputeWorldBound(prim).ComputeAlignedRange()
    except Exception:      # Tf.ErrorException from a malformed transform: validate reports it
        return None
    if box.IsEmpty():
        return None
    lo, hi = np.array(box.GetMin(), dtype=np.float64), np.array(box.GetMax(), dtype=np.float64)
    return (lo, hi) if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) else None


def seed_problems(stage: Usd.Stage, ignition: Usd.Prim, mpu: float, world) -> list[Problem]:
    """A warning when a seed of ``ignition`` lies far from its target (see the module doc).

    ``world``: the ignition's 4x4 local-to-world matrix (column vectors), or None
    when it has none that is usable (then nothing is said here).
    """
    rel = ignition.GetRelationship(T.IGNITION_TARGET)
    try:
        targets = rel.GetTargets() if rel else []
        pts = ignition.GetAttribute(T.IGNITION_POINTS).Get()
    except Exception:      # wrongly typed: validate reports it
        return []
    if world is None or len(targets) != 1 or pts is None or len(pts) == 0:
        return []
    target = stage.GetPrimAtPath(targets[0])
    if not target or not target.IsActive():
        return []
    box = _world_box(target)
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    if box is None or not np.all(np.isfinite(pts)):
        return []
    lo, hi = box
    seeds = pts @ world[:3, :3].T + world[:3, 3]
    dist = np.linalg.norm(np.maximum(np.maximum(lo - seeds, seeds - hi), 0.0), axis=1)
    size = float(np.linalg.norm(hi - lo))
    k = int(np.argmax(dist))
    if not (math.isfinite(dist[k]) and dist[k] > SEED_FAR_FACTOR * max(size, 1e-300)):
        return []
    return [Problem(str(ignition.GetPath()), T.IGNITION_POINTS,
                    f"seed {k} lies {dist[k] * mpu:.3g} m from its target {targets[0]}, which is "
                    f"{size * mpu:.3g} m across (more than {SEED_FAR_FACTOR:g} times its size): it is "
                    "projected onto the nearest point of the target; check the seed's units "
                    "(metersPerUnit) and the ignition's transform", "warning")]


def subset_fuel_problem(prim: Usd.Prim) -> Problem | None:
    """The answer for a ``GeomSubset`` given as a fuel (None for any other prim)."""
    if prim.GetTypeName() != "GeomSubset":
        return None
    mesh = prim.GetParent()
    return Problem(str(prim.GetPath()), "apiSchemas",
                   f"a GeomSubset cannot be a fuel (its faces are part of the mesh {mesh.GetPath()}): "
                   f"apply FireFuelAPI to {mesh.GetPath()} and give the faces that must not burn no fuel "
                   f"with the per-vertex primvar {T.PRIMVAR_FUEL_DENSITY} (0 where nothing burns)")
