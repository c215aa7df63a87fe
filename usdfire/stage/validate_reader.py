"""Typed values of one prim for the validation pass (:class:`PropertyReader`).

A property whose type is already reported wrong (:mod:`usdfire.stage.typed`) is
skipped, so one mistake is one problem.
"""
from __future__ import annotations

import math

from pxr import Usd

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

    def scalar(self, name: str, lo: float | None = None, hi: float | None = None, *,
               lo_open: bool = False, hi_open: bool = False, why: str = "",
               rule: str | None = None) -> None:
        """Every authored value of ``name`` finite and within [lo, hi] (open ends when asked);
        ``rule``: the range as the message states it (e.g. :attr:`usdfire.ranges.Range.rule`)."""
        for t, v in self.values(name):
            at = "" if t is None else f" at time {t:g}"
            ok = math.isfinite(v) and (lo is None or (v > lo if lo_open else v >= lo)) \
                and (hi is None or (v < hi if hi_open else v <= hi))
            if not ok:
                rng = [rule] if rule else []
                if lo is not None and not rule:
                    rng.append(f"{'>' if lo_open else '>='} {lo:g}")
                if hi is not None and not rule:
                    rng.append(f"{'<' if hi_open else '<='} {hi:g}")
                self.out.append(Problem(self.path, name, f"value {v!r}{at} must be finite"
                                        + (f" and {' and '.join(rng)}" if rng else "") + why))
                return
