"""Checks a stage before it is simulated: one pass serving ``check``, ``info`` and ``simulate``.

Every problem names the prim path and the attribute, so a TD can fix it in
their DCC. ``usdfire check`` prints them all and exits 1 when any is an error;
:func:`usdfire.stage.read.read` (behind ``info`` and ``simulate``) runs the same
:func:`check` and refuses a stage with errors, so whatever would stop ``info``
or ``simulate`` is reported by ``check`` first:

* types: every ``fire:*`` property and fuel primvar read by the schema's type
  (:mod:`usdfire.stage.typed`); time samples refused where the solvers read a
  setting once, every sample of an animated one checked;
* values: finite and in range (each attribute's range is in its message; the
  run-bounding limits live in :mod:`usdfire.limits`);
* stage metadata: ``upAxis`` Y or Z, ``metersPerUnit`` > 0,
  ``timeCodesPerSecond`` and the frame range finite and bounded;
* geometry: points, faces, primvars (indices applied), world transforms finite
  and invertible, fuels neither vanishing nor astronomically far;
* files: fuel and wind VDBs opened through the guarded reader
  (:mod:`usdfire.stage.files`), sublayers checked;
* participants: inactive prims are not fuels; fuels inside instances refused.
"""
from __future__ import annotations

import math

from pxr import Usd, UsdGeom

import usdfire  # noqa: F401
from usdfire import tokens as T
from usdfire.stage import typed
from usdfire.stage.problems import Problem, StageError, errors
from usdfire.stage.query import participants, relationship_targets, simulation_prims, world_matrix
from usdfire.stage.reference_checks import seed_problems, subset_fuel_problem, unloaded_problem
from usdfire.stage.validate_fuel import check_fuel, check_ignition, check_wind, instance_note, is_surface_fuel
from usdfire.stage.validate_metadata import check_layers, check_metadata
from usdfire.stage.validate_simulation import check_run_bounds, check_simulation, frame_range
from usdfire.stage.validate_usd import scoped_validation, usd_validation_problems

__all__ = ["Problem", "StageError", "check", "errors", "usd_validation_problems"]


def check(stage: Usd.Stage, sim_path: str | None = None, strict: bool = False) -> list[Problem]:
    """Every problem that would stop (errors) or surprise (warnings) a simulation.

    One pass serves ``check``, ``info`` and ``simulate``. UsdValidation findings
    are scoped (:func:`usd_validation_problems`): errors on the prims taking part
    in the fire, warnings elsewhere unless ``strict``. Units and axes
    (:mod:`usdfire.stage.units`) and fire opinions hidden by instancing
    (:mod:`usdfire.stage.instancing`) are checked too.
    """
    from usdfire.stage.instancing import instancing_problems
    from usdfire.stage.units import units_problems

    out = check_layers(stage)
    if errors(out):   # a layer that does not open: USD's validators would only repeat it, or raise
        return out
    out += [Problem(*f) for f in units_problems(stage) + instancing_problems(stage)]
    out += check_metadata(stage)
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    mpu = mpu if math.isfinite(mpu) and mpu > 0 else 1.0
    sims = simulation_prims(stage)
    sim = None
    if sim_path:
        sim = stage.GetPrimAtPath(sim_path)
        if not sim or sim.GetTypeName() != T.FIRE_SIMULATION:
            return (scoped_validation(stage, None, strict) + out
                    + [Problem(sim_path, "", "no FireSimulation prim at this path")])
    elif len(sims) > 1:
        out.append(Problem(str(sims[0].GetPath()), "",
                           f"{len(sims)} FireSimulation prims; choose one with --sim", "warning"))
    if sim is None and sims:
        sim = sims[0]
    where = sim if sim is not None else stage.GetPrimAtPath(T.DEFAULT_SIM_PATH)
    if where and not where.IsActive():
        return out + [Problem(str(where.GetPath()), "active",
                              "the FireSimulation is inactive (active = false), and the output is written "
                              "under it: activate it, or remove it to simulate with the schema defaults")]
    if sim is not None:
        out += check_simulation(stage, sim)
    fuels, ignitions, winds = participants(stage, sim)
    for p in fuels:
        if p.IsInstanceProxy() and any(q.path == str(p.GetPath()) for q in out):
            continue    # the instancing answer is said (usdfire.stage.instancing), and only it
        if unloaded_problem(p) is not None:
            out.append(unloaded_problem(p))
        elif subset_fuel_problem(p) is not None:
            out.append(subset_fuel_problem(p))
        elif not p.HasAPI(T.FIRE_FUEL_API):
            out.append(Problem(str(p.GetPath()), "apiSchemas",
                               f"listed in fire:fuels but has no FireFuelAPI{instance_note(p)}"))
        else:
            out += check_fuel(p, mpu)
    burnable = [p for p in fuels if p.HasAPI(T.FIRE_FUEL_API) and not p.IsInstanceProxy()]
    listed = relationship_targets(sim, T.SIM_FUELS) if sim else []
    if not fuels and not (listed and not any(stage.GetPrimAtPath(t) for t in listed)):  # else: each named
        out.append(Problem(str(sim.GetPath()) if sim else "/", T.SIM_FUELS,
                           "no active prim with FireFuelAPI on the stage"))
    elif burnable and all(typed.get(p, T.FUEL_COMBUSTIBLE) is False for p in burnable):
        out.append(Problem(str(fuels[0].GetPath()), T.FUEL_COMBUSTIBLE,
                           "every fuel is non-combustible: nothing can burn"))
    for p in ignitions:
        found = check_ignition(stage, p, mpu)
        out += found or seed_problems(stage, p, mpu, world_matrix(p))
    if fuels and not ignitions:
        out.append(Problem(str(sim.GetPath()) if sim else "/", T.SIM_IGNITIONS,
                           "no FireIgnition: nothing will ignite", "warning"))
    for p in winds:
        out += check_wind(p, mpu)
    out += check_run_bounds(stage, sim, any(is_surface_fuel(p) for p in fuels))
    if not errors(out):               # fuels that cannot move the way they do over the run
        from usdfire.stage.rigid import motion_problems

        out += motion_problems([p for p in fuels if p.HasAPI(T.FIRE_FUEL_API)], *frame_range(stage, sim))
    return scoped_validation(stage, sim, strict) + out
