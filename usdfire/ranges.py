"""The allowed range of every numeric usdFire setting, in one table.

Ranges are in the schema's own units (the same numbers as the ``range`` in each
property's doc in ``schema/schema.usda``; ``tests/test_ranges.py`` checks that
the two agree). Unit conversion (metres to stage units) scales a value by a
positive factor, so a range with bounds 0 or infinity holds before and after it.

Everything that checks a value against its range asks this module:
:mod:`usdfire.stage.validate` (the one validation pass over a stage),
:mod:`usdfire.solver_params` (which builds and checks every solver's params,
also for inputs built without a stage) and :mod:`usdfire.voxel.domain`. The
fuel and wind checks of the validation pass still spell their bounds and are
to ask this table too.
Plain data: imports nothing from the project but the attribute names.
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
        return above and below

    @property
    def rule(self) -> str:
        """The requirement in words: ">= 0", "> 0" or "in [1, 64]"."""
        if math.isinf(self.hi):
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        return f"in {self}"

    def __str__(self) -> str:
        """Interval notation as the schema docs write it: "[0, inf)", "(0, inf)", "[1, 64]"."""
        hi = "inf" if math.isinf(self.hi) else f"{self.hi:g}"
        return (f"{'(' if self.lo_open else '['}{self.lo:g}, {hi}"
                f"{')' if self.hi_open or math.isinf(self.hi) else ']'}")


NON_NEGATIVE = Range(0.0)
POSITIVE = Range(0.0, lo_open=True)

#: attribute name -> allowed range (schema units). ``fire:fluid:resolution``
#: applies to each of its three components.
RANGES: dict[str, Range] = {
    T.FUEL_DENSITY: NON_NEGATIVE,
    T.FUEL_OXYGEN: NON_NEGATIVE,
    T.FUEL_BURN_DURATION: POSITIVE,
    T.FUEL_ISOVALUE: POSITIVE,
    T.WIND_RADIUS: NON_NEGATIVE,
    T.WIND_FREQUENCY: POSITIVE,
    T.SPREAD_SPEED: Range(0.0, limits.MAX_SPREAD_SPEED, hi_open=False),   # m/s; above: absurd work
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
    T.FLUID_AMBIENT: POSITIVE,      # (after the look: keeps the order in which `check` reports)
}


def simulation_scalars() -> list[str]:
    """The scalar float ``FireSimulation`` settings that have a range (``fire:spread:*``,
    ``fire:flames:*``, ``fire:fluid:*``, ``fire:look:*``; not the int ``segments`` and
    ``resolution``): those with bound >= first, then those > , each in table order."""
    names = [n for n in RANGES if n.split(":")[1] in ("spread", "flames", "fluid", "look")
             and n not in (T.FLAMES_SEGMENTS, T.FLUID_RESOLUTION)]
    return sorted(names, key=lambda n: RANGES[n].lo_open)
