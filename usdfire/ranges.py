"""The allowed range of every numeric usdFire setting, in one table, and the one check against it.

Ranges are in the schema's own units (the same numbers as the ``range`` in each
property's doc in ``schema/schema.usda``; ``tests/test_ranges.py`` checks that
the two agree). Unit conversion (metres to stage units) scales a value by a
positive factor, so a range with bounds 0 or infinity holds before and after it.
A row may carry a ``cap``: a run-bounding upper limit from :mod:`usdfire.limits`
that is not part of the schema's range but is refused the same way.

:func:`violation` is the one check. The validation pass calls it for every
authored value of every property in the table that the prim's schema declares
(fuels, ignitions, winds, the simulation; :mod:`usdfire.stage.validate_reader`),
and the Python API for inputs built without a stage calls it for the same
values (:func:`usdfire.solver_params.check`); nothing else compares a setting
with its range (what bounds a whole run, e.g. frames or flame sub-steps against
the frame rate, is :mod:`usdfire.limits`' and the validation pass's).
``tests/test_ranges.py`` patches the table and sees both follow.
Plain data: imports nothing from the project but the attribute names and limits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from usdfire import limits
from usdfire import tokens as T

INF = math.inf


@dataclass(frozen=True)
class Range:
    """A closed or half-open interval; ``lo_open``/``hi_open`` exclude the bound."""

    lo: float
    hi: float = INF
    lo_open: bool = False
    hi_open: bool = True        #: an infinite bound is always open
    cap: float = INF            #: run-bounding upper limit (closed), not part of the schema's range
    unit: str = ""              #: the unit the bound is in when it is not the stage's, e.g. "m/s"

    def contains(self, value) -> bool:
        """True when ``value`` is a finite number inside the interval."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            return False
        if not math.isfinite(v):
            return False
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return above and below and v <= self.cap

    @property
    def rule(self) -> str:
        """The requirement in words: ">= 0", "> 0", "in [1, 64]", ">= 0 and <= 1000", or ""
        for a value that only has to be a finite number."""
        if math.isinf(self.lo) and math.isinf(self.hi):
            words = ""
        elif math.isinf(self.hi):
            words = f"{'>' if self.lo_open else '>='} {self.lo:g}"
        else:
            words = f"in {self}"
        if math.isfinite(self.cap):
            words = f"{words} and <= {self.cap:g}" if words else f"<= {self.cap:g}"
        return words

    def __str__(self) -> str:
        """Interval notation as the schema docs write it: "[0, inf)", "(0, inf)", "[1, 64]"."""
        hi = "inf" if math.isinf(self.hi) else f"{self.hi:g}"
        return (f"{'(' if self.lo_open or math.isinf(self.lo) else '['}{self.lo:g}, {hi}"
                f"{')' if self.hi_open or math.isinf(self.hi) else ']'}")


NON_NEGATIVE = Range(0.0)
POSITIVE = Range(0.0, lo_open=True)
FINITE = Range(-INF, lo_open=True)      #: any finite number
#: a fuel factor: the schema allows any value >= 0; above the cap a run is absurd work
FUEL_FACTOR = Range(0.0, cap=limits.MAX_FUEL_FACTOR)

#: attribute name -> allowed range (schema units). ``fire:fluid:resolution``
#: applies to each of its three components, the per-vertex fuel primvars to each value.
RANGES: dict[str, Range] = {
    T.FUEL_DENSITY: FUEL_FACTOR,
    T.FUEL_OXYGEN: FUEL_FACTOR,
    T.FUEL_BURN_DURATION: POSITIVE,
    T.FUEL_ISOVALUE: POSITIVE,
    T.FUEL_VOXEL_SIZE: NON_NEGATIVE,
    T.PRIMVAR_FUEL_DENSITY: FUEL_FACTOR,
    T.PRIMVAR_OXYGEN: FUEL_FACTOR,
    T.IGNITION_TIME: FINITE,
    T.WIND_SPEED: FINITE,
    T.WIND_RADIUS: NON_NEGATIVE,
    T.WIND_FREQUENCY: POSITIVE,
    T.SIM_START: FINITE,
    T.SIM_END: FINITE,
    T.SPREAD_SPEED: Range(0.0, limits.MAX_SPREAD_SPEED, hi_open=False, unit="m/s"),  # above: absurd work
    T.SPREAD_WIND_FACTOR: NON_NEGATIVE,
    T.SPREAD_SLOPE_FACTOR: NON_NEGATIVE,
    T.FLAMES_DENSITY: NON_NEGATIVE,
    T.FLAMES_SEGMENTS: Range(1, 64, hi_open=False),
    T.FLAMES_LIFETIME: POSITIVE,
    T.FLAMES_PEAK_LENGTH: POSITIVE,
    T.FLAMES_DETACH_RATE: NON_NEGATIVE,
    T.FLAMES_BUOYANCY: NON_NEGATIVE,
    T.FLUID_RESOLUTION: Range(8, 1024, hi_open=False),
    T.FLUID_VISCOSITY: NON_NEGATIVE,
    T.FLUID_BUOYANCY: NON_NEGATIVE,
    T.FLUID_COOLING: NON_NEGATIVE,
    T.FLUID_HEAT_RATE: NON_NEGATIVE,
    T.FLUID_SMOKE_RATE: NON_NEGATIVE,
    T.LOOK_ISOVALUE: POSITIVE,
    T.LOOK_INTENSITY: NON_NEGATIVE,
    T.LOOK_EXPOSURE: FINITE,
    T.FLUID_AMBIENT: POSITIVE,      # (after the look: keeps the order in which `check` reports)
}


def violation(name: str, value) -> str | None:
    """The one range check: None when ``value`` (schema units) is inside ``RANGES[name]``,
    else what it must be, e.g. "must be finite and >= 0" or "must be finite and in
    [0, 1000] (m/s)". A tuple (``fire:fluid:resolution``) is checked component by
    component."""
    r = RANGES[name]
    parts = value if isinstance(value, (tuple, list)) else (value,)
    if all(r.contains(v) for v in parts):
        return None
    rule = r.rule
    each = "each component " if isinstance(value, (tuple, list)) else ""
    return (f"{each}must be finite" + (f" and {rule}" if rule else "")
            + (f" ({r.unit})" if r.unit else ""))


def check_order(names) -> list[str]:
    """``names`` in the order the validation pass reports them: bound >= first, then >,
    each in table order."""
    table = list(RANGES)
    return sorted(names, key=lambda n: (RANGES[n].lo_open and math.isfinite(RANGES[n].lo),
                                        table.index(n)))


def simulation_scalars() -> list[str]:
    """The scalar float ``FireSimulation`` settings that have a bound (``fire:spread:*``,
    ``fire:flames:*``, ``fire:fluid:*``, ``fire:look:*``; not the int ``segments`` and
    ``resolution``): those with bound >= first, then those > , each in table order."""
    names = [n for n in RANGES if n.split(":")[1] in ("spread", "flames", "fluid", "look")
             and n not in (T.FLAMES_SEGMENTS, T.FLUID_RESOLUTION) and RANGES[n] is not FINITE]
    return check_order(names)
