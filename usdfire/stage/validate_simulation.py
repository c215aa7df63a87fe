"""The ``FireSimulation`` prim in the validation pass: its settings in range
(:mod:`usdfire.ranges`), the fluid domain and boundary, the look, its
relationships' targets, and the run bounded (frames, flame sub-steps).
"""
from __future__ import annotations

import math

import numpy as np
from pxr import Usd

from usdfire import limits
from usdfire import tokens as T
from usdfire.stage.problems import Problem
from usdfire.stage.query import relationship_targets
from usdfire.stage.reference_checks import missing_target
from usdfire.stage.validate_reader import PropertyReader


def frame_range(stage: Usd.Stage, sim: Usd.Prim | None) -> tuple[float, float]:
    start = end = None
    if sim is not None:
        r = PropertyReader(sim, [])
        start, end = r.get(T.SIM_START), r.get(T.SIM_END)
        if sim.GetAttribute(T.SIM_START) and not sim.GetAttribute(T.SIM_START).HasAuthoredValue():
            start = None
        if sim.GetAttribute(T.SIM_END) and not sim.GetAttribute(T.SIM_END).HasAuthoredValue():
            end = None
    start = float(stage.GetStartTimeCode()) if start is None else start
    end = float(stage.GetEndTimeCode()) if end is None else end
    return start, end


def check_simulation(stage: Usd.Stage, sim: Usd.Prim) -> list[Problem]:
    path = str(sim.GetPath())
    out: list[Problem] = []
    r = PropertyReader(sim, out)
    r.check_ranges()        # every setting of the range table (usdfire.ranges)
    bnd = r.get(T.FLUID_BOUNDARY)
    if bnd is not None and bnd not in T.FLUID_BOUNDARIES:
        out.append(Problem(path, T.FLUID_BOUNDARY, f"value {bnd!r} is not one of {list(T.FLUID_BOUNDARIES)}"))
    lo, hi = r.get(T.FLUID_DOMAIN_MIN), r.get(T.FLUID_DOMAIN_MAX)
    if {T.FLUID_DOMAIN_MIN, T.FLUID_DOMAIN_MAX} & r.bad:
        pass
    elif (lo is None) != (hi is None):
        out.append(Problem(path, T.FLUID_DOMAIN_MAX if hi is None else T.FLUID_DOMAIN_MIN,
                           "fire:fluid:domainMin and domainMax must be authored together"))
    elif lo is not None and not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        out.append(Problem(path, T.FLUID_DOMAIN_MAX, "fire:fluid:domainMin/domainMax must be finite"))
    elif lo is not None and not np.all(hi > lo):
        out.append(Problem(path, T.FLUID_DOMAIN_MAX, f"domainMax {tuple(hi)} must exceed domainMin {tuple(lo)}"))
    out += check_look(sim, r)
    for rel_name in (T.SIM_FUELS, T.SIM_IGNITIONS, T.SIM_WINDS):
        if rel_name in r.bad:
            continue
        for target in relationship_targets(sim, rel_name):
            p = stage.GetPrimAtPath(target)
            if not p:
                out.append(Problem(path, rel_name, missing_target(stage, target)))
            elif not p.IsActive():
                out.append(Problem(path, rel_name, f"target {target} is inactive (active = false): "
                                                   "not simulated", "warning"))
    return out


def check_look(sim: Usd.Prim, r: PropertyReader) -> list[Problem]:
    """The look's colours and thresholds (:func:`usdfire.stage.look.look_problems`; its
    scalars are in the range table, checked with every other setting)."""
    from usdfire.stage.look import look_problems

    path = str(sim.GetPath())
    return [Problem(path, attr, msg) for attr, msg in look_problems(sim, order=True, with_ranges=False,
                                                                    skip=frozenset(r.bad))]


def check_run_bounds(stage: Usd.Stage, sim: Usd.Prim | None, surface: bool) -> list[Problem]:
    """Frame count and flame sub-steps bounded (:mod:`usdfire.limits`)."""
    where = str(sim.GetPath()) if sim is not None else "/"
    fps = float(stage.GetTimeCodesPerSecond())
    start, end = frame_range(stage, sim)
    out = []
    if not (math.isfinite(start) and math.isfinite(end)):
        return out   # reported with the attribute / metadata that holds it
    if end < start:
        return [Problem(where, T.SIM_END if sim is not None else "endTimeCode",
                        f"end time {end:g} is before start time {start:g}")]
    frames = math.floor(end - start + 1e-9) + 1
    if frames > limits.MAX_FRAMES:
        out.append(Problem(where, T.SIM_END if sim is not None else "endTimeCode",
                           f"the range {start:g}..{end:g} is {frames} frames (at most {limits.MAX_FRAMES})"))
    lo_fps, hi_fps = limits.TIME_CODES_PER_SECOND
    if sim is None or not surface or not (math.isfinite(fps) and lo_fps <= fps <= hi_fps):
        return out
    r = PropertyReader(sim, [])
    if not r.get(T.FLAMES_ENABLED) or T.FLAMES_LIFETIME in r.bad:
        return out
    life = r.get(T.FLAMES_LIFETIME)
    if life is None or not (math.isfinite(life) and life > 0):
        return out
    lo = 8.0 / (fps * limits.MAX_FLAME_SUBSTEPS_PER_FRAME)
    hi = limits.MAX_FLAME_PREROLL_FRAMES / (1.2 * fps)
    if not lo <= life <= hi:
        out.append(Problem(where, T.FLAMES_LIFETIME,
                           f"value {life:g} s at {fps:g} frames/s must be in [{lo:.3g}, {hi:.3g}] s: flames "
                           f"sub-step at lifetime/8 (at most {limits.MAX_FLAME_SUBSTEPS_PER_FRAME} sub-steps "
                           f"a frame) and pre-roll 1.2 lifetimes (at most "
                           f"{limits.MAX_FLAME_PREROLL_FRAMES} frames)"))
    return out
