"""The UsdValidation part of the validation pass: every registered validator's
findings, scoped to the prims that take part in the fire.

Findings on the fire setup (:func:`fire_scope`) are errors, except from the
validator families that never change what is simulated; the rest are warnings
unless ``strict``.
"""
from __future__ import annotations

from pxr import Usd, UsdValidation

from usdfire import tokens as T
from usdfire.stage.problems import Problem
from usdfire.stage.query import participants, relationship_targets, safe_message
from usdfire.stage.validate_metadata import missing_format_note


#: UsdValidation families whose findings never change what is simulated (shading,
#: lights, skinning, physics, media): on a fuel they are warnings like elsewhere
NON_FIRE_VALIDATORS = ("usdShadeValidators:", "usdLuxValidators:", "usdSkelValidators:",
                       "usdPhysicsValidators:", "usdMediaValidators:")


#: findings outside the fire setup listed one by one before the summary line
LISTED_FINDINGS = 5


def _validation_findings(stage: Usd.Stage) -> list[tuple[str, str, str]]:
    """(prim path or "/", validator name, message) of every Error-type UsdValidation finding."""
    registry = UsdValidation.ValidationRegistry()
    ctx = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    out = []
    for err in ctx.Validate(stage):
        if err.GetType() != UsdValidation.ValidationErrorType.Error:
            continue
        sites = err.GetSites()
        path = str(sites[0].GetPrim().GetPath()) if sites and sites[0].GetPrim() else "/"
        validator = err.GetValidator()
        vname = validator.GetMetadata().name if validator else ""
        message = f"[{err.GetName()}] {err.GetMessage()}"
        if err.GetName() == "CompositionError" or "Composition" in vname:
            message += missing_format_note(err.GetMessage())
        out.append((path, vname, message))
    return sorted(out)       # the validators run in parallel: their order is not the stage's


def _in_scope(path: str, validator: str, scope) -> bool:
    if validator.startswith(NON_FIRE_VALIDATORS):
        return False
    return any(path == s or path.startswith(s.rstrip("/") + "/") for s in scope)


def usd_validation_problems(stage: Usd.Stage, scope=None, strict: bool = False) -> list[Problem]:
    """Findings of every validator registered with ``pxr.UsdValidation``.

    Without ``scope`` every Error-type finding is an error (the output layer is
    held to that). With ``scope`` (the prim paths that take part in the fire,
    :func:`fire_scope`), a finding on one of those prims or below is an error,
    except from the validator families of :data:`NON_FIRE_VALIDATORS`; every other
    finding is a warning: the first :data:`LISTED_FINDINGS` are listed, then one
    line with their count. ``strict`` makes all of them errors, each listed.
    Composition errors about file formats this USD build lacks say so.
    """
    findings = _validation_findings(stage)
    if scope is None:
        return [Problem(path, "", message) for path, _v, message in findings]
    out, outside = [], []
    for path, validator, message in findings:
        if _in_scope(path, validator, scope):
            out.append(Problem(path, "", message))
        elif strict:
            out.append(Problem(path, "", message + " (outside the fire setup; an error with --strict)"))
        else:
            outside.append(Problem(path, "", message, "warning"))
    if outside:
        out += outside[:LISTED_FINDINGS]
        shown = min(len(outside), LISTED_FINDINGS)
        out.append(Problem("/", "", f"{len(outside)} UsdValidation finding(s) outside the fire setup "
                                    f"({shown} listed); they do not block a run (--strict makes "
                                    "them errors)", "warning"))
    return out


def fire_scope(stage: Usd.Stage, sim: Usd.Prim | None) -> set[str]:
    """Prim paths taking part in the fire: the simulation prim, its fuels, ignitions
    (and their targets) and winds."""
    fuels, ignitions, winds = participants(stage, sim)
    scope = {str(p.GetPath()) for p in fuels + ignitions + winds}
    if sim is not None:
        scope.add(str(sim.GetPath()))
    for ig in ignitions:
        scope.update(str(t) for t in relationship_targets(ig, T.IGNITION_TARGET))
    return scope


def scoped_validation(stage: Usd.Stage, sim: Usd.Prim | None, strict: bool) -> list[Problem]:
    """:func:`usd_validation_problems` scoped to the fire setup; a validator that
    raises (a composition error) is one problem, and missing stage metadata, which
    has safe defaults and its own checks here, is a warning."""
    try:
        found = usd_validation_problems(stage, fire_scope(stage, sim), strict)
    except Exception as exc:  # Tf.ErrorException from a composition error
        found = [Problem("/", "", f"USD validation failed: {safe_message(exc)}")]
    return [Problem(p.path, p.attribute, p.message, "warning")
            if ("Metadata" in p.message or "defaultPrim" in p.message) else p
            for p in found]
