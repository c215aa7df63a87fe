"""The stage read in one place: opening, transforms, the simulation prim, relationships, fallbacks.

Both readers (:mod:`usdfire.stage.read` for the solvers, :mod:`usdfire.stage.render_read`
for the renderer) and the validation pass ask this module, so a stage is opened with
one error contract and a prim's world transform, the FireSimulation lookup and a
relationship's targets are computed one way:

* :func:`open_stage` raises :class:`~usdfire.stage.problems.StageError` (a
  ``ValueError``) naming the file for a missing file, a layer USD cannot parse and
  a layer of bytes that are not text; it never lets ``Tf.ErrorException`` through;
* :func:`world_matrix` is the local-to-world 4x4 in column-vector convention
  (USD stores row vectors), at a time code;
* :func:`simulation_prims` / :func:`find_simulation` / :func:`require_simulation`
  find the ``FireSimulation`` prim(s);
* :func:`relationship_targets` never raises (a property authored as an attribute
  where the schema has a relationship is reported by the type check instead);
* :func:`participants` lists the fuels, ignitions and winds a simulation takes;
* :func:`schema_definition` / :func:`schema_fallback` read a schema's definition and
  fallback values from the registry.
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom

import usdfire  # noqa: F401  (schema registered before any stage is opened)
from usdfire import tokens as T
from usdfire.stage.problems import Problem, StageError


def safe_message(exc: BaseException) -> str:
    """``str(exc)`` for USD's exceptions, whose text may hold bytes that are not UTF-8."""
    try:
        text = str(exc)
    except UnicodeDecodeError:
        return (f"{type(exc).__name__} (its message holds bytes that are not UTF-8: the file has "
                "corrupt or non-text bytes)")
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return " / ".join(dict.fromkeys(lines)) or type(exc).__name__


def open_stage(path: str | Path) -> Usd.Stage:
    """Open a stage read-only in spirit (usdfire never saves it); :class:`StageError`
    naming the file when it is missing or USD cannot open it."""
    path = Path(path)
    if not path.is_file():
        raise StageError([Problem(str(path), "", "stage file not found")])
    from usdfire.stage.diagnostics import stderr_tap
    try:
        with stderr_tap():        # composition's warnings from worker threads: collected, not printed
            stage = Usd.Stage.Open(str(path))
    except Exception as exc:  # pxr raises Tf.ErrorException
        raise StageError([Problem(str(path), "", f"cannot open stage: {safe_message(exc)}")]) from None
    if stage is None:
        raise StageError([Problem(str(path), "", "cannot open stage")])
    return stage


def world_matrix(prim: Usd.Prim, time=Usd.TimeCode.Default()) -> np.ndarray:
    """4x4 local-to-world of ``prim`` at ``time`` (column vectors: ``M @ [x, y, z, 1]``).

    Raises ``Tf.ErrorException`` for a malformed xformOp; the validation pass
    reports that before a reader gets here."""
    tc = time if isinstance(time, Usd.TimeCode) else Usd.TimeCode(float(time))
    m = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(tc) if prim.IsA(UsdGeom.Xformable) \
        else UsdGeom.XformCache(tc).GetLocalToWorldTransform(prim)
    return np.array(m, dtype=np.float64).T


def transform_points(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N, 3) points through a column-vector 4x4."""
    return pts @ m[:3, :3].T + m[:3, 3]


def simulation_prims(stage: Usd.Stage) -> list[Usd.Prim]:
    """Every ``FireSimulation`` prim, in traversal order."""
    return [p for p in stage.Traverse() if p.GetTypeName() == T.FIRE_SIMULATION]


def find_simulation(stage: Usd.Stage, sim_path: str | None = None) -> Usd.Prim | None:
    """The prim at ``sim_path`` (unchecked: the validation pass reports a wrong one),
    else the first FireSimulation, else None."""
    if sim_path:
        return stage.GetPrimAtPath(sim_path)
    sims = simulation_prims(stage)
    return sims[0] if sims else None


def require_simulation(stage: Usd.Stage, sim_path: str | None, why: str = "") -> Usd.Prim:
    """The FireSimulation prim at ``sim_path``, or the first one; :class:`StageError` if none
    (``why``: what the caller needs it for, appended to the message)."""
    if sim_path:
        prim = stage.GetPrimAtPath(sim_path)
        if not prim or prim.GetTypeName() != T.FIRE_SIMULATION:
            raise StageError([Problem(sim_path, "", "no FireSimulation prim at this path")])
        return prim
    sims = simulation_prims(stage)
    if not sims:
        raise StageError([Problem("/", "", "no FireSimulation prim on the stage" + why)])
    return sims[0]


def relationship_targets(prim: Usd.Prim, name: str) -> list:
    """Targets of relationship ``name`` ([] when it is absent or authored as something else)."""
    rel = prim.GetRelationship(name)
    if not rel:
        return []
    try:
        return list(rel.GetTargets())
    except Exception:  # Tf.ErrorException: "is not a relationship" (reported by the type check)
        return []


def participants(stage: Usd.Stage, sim: Usd.Prim | None):
    """(fuel prims, ignition prims, wind prims) of a simulation: its relationships, or all.

    Inactive prims (``active = false``) never take part, even when a relationship
    lists them (``check`` warns about those).
    """
    def chosen(rel_name, predicate):
        targets = relationship_targets(sim, rel_name) if sim else []
        if targets:
            return [p for p in (stage.GetPrimAtPath(t) for t in targets) if p and p.IsActive()]
        return [p for p in stage.Traverse() if predicate(p)]
    fuels = chosen(T.SIM_FUELS, lambda p: p.HasAPI(T.FIRE_FUEL_API))
    ignitions = chosen(T.SIM_IGNITIONS, lambda p: p.GetTypeName() == T.FIRE_IGNITION)
    winds = chosen(T.SIM_WINDS, lambda p: p.GetTypeName() == T.FIRE_WIND)
    return fuels, ignitions, winds


@functools.lru_cache(maxsize=None)
def schema_definition(schema: str) -> Usd.PrimDefinition:
    """The registry's definition of ``schema``: a concrete prim type or an applied API."""
    reg = Usd.SchemaRegistry()
    return reg.FindConcretePrimDefinition(schema) or reg.FindAppliedAPIPrimDefinition(schema)


def schema_fallback(name: str, schema: str = T.FIRE_SIMULATION):
    """The registered fallback of attribute ``name`` of ``schema`` (a concrete prim type or
    an applied API), as USD holds it; None when the schema does not declare it."""
    return schema_definition(schema).GetAttributeFallbackValue(name)
