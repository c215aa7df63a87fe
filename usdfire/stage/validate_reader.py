"""Typed values of one prim for the validation pass (:class:`PropertyReader`).

A property whose type is already reported wrong (:mod:`usdfire.stage.typed`) is
skipped, so one mistake is one problem.
"""
from __future__ import annotations

import numpy as np
from pxr import Usd

from usdfire import ranges

from usdfire.stage import typed
from usdfire.stage.problems import Problem


class PropertyReader:
    """Typed values of one prim, skipping properties whose type is already reported wrong."""

    def __init__(self, prim: Usd.Prim, out: list[Problem]):
        self.prim = prim
        self.path = str(prim.GetPath())
        found = typed.property_problems(prim)
        out += found
        self.bad = {p.attribute for p in found if p.severity == "error"}
        self.out = out

    def get(self, name: str):
        if name in self.bad:
            return None
        try:
            return typed.get(self.prim, name)
        except (TypeError, ValueError) as exc:   # a value that does not convert to its own type
            self.out.append(Problem(self.path, name, f"value cannot be read as its type: {exc}"))
            self.bad.add(name)
            return None

    def values(self, name: str) -> list[tuple[float | None, object]]:
        """(time or None, converted value) for the default and every time sample."""
        if name in self.bad:
            return []
        attr = self.prim.GetAttribute(name)
        want = typed.family(typed.expected_types(self.prim).get(name, ""))
        out = []
        for t, v in typed.samples(attr):
            try:
                out.append((t, typed.convert(want, v)))
            except (TypeError, ValueError) as exc:
                self.out.append(Problem(self.path, name, f"value {v!r} cannot be read: {exc}"))
                self.bad.add(name)
                return []
        return out

    def in_range(self, name: str) -> None:
        """Every authored value of ``name`` (default and time samples) through the one range
        check, :func:`usdfire.ranges.violation`; the first outside is one problem naming the
        value, its time and the bound."""
        for t, v in self.values(name):
            value = tuple(int(x) for x in v) if isinstance(v, np.ndarray) else v
            broken = ranges.violation(name, value)
            if broken:
                at = "" if t is None else f" at time {t:g}"
                self.out.append(Problem(self.path, name, f"value {value!r}{at} {broken}"))
                return

    def check_ranges(self) -> None:
        """:meth:`in_range` for every row of :data:`usdfire.ranges.RANGES` that the prim's
        schema declares (per-vertex primvars are checked with their mesh)."""
        declared = typed.expected_types(self.prim)
        for name in ranges.check_order(n for n in ranges.RANGES
                                       if n in declared and not declared[n].endswith("[]")):
            self.in_range(name)
