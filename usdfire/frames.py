"""Frame numbers in file names, and frame ranges on the command line (no ``pxr``).

**File numbering rule** (``.vdb`` caches and rendered images alike): a file's
frame number is its USD time code, written with

* the integer part zero-padded to at least ``pad`` digits (4 by default, or the
  number of ``#`` in a render pattern), a minus sign first for negative codes;
* a fractional part only when some code of the run is fractional: then every
  file of the run gets the same number of decimals, the fewest (at most 3)
  that write each of the run's codes exactly.

So a run over codes 1..96 writes ``Smoke.0001.vdb`` .. ``Smoke.0096.vdb``, one
numbered from 1001 writes ``Smoke.1001.vdb``, and one over 1000.5, 1001.5, ...
writes ``Smoke.1000.5.vdb``, ``Smoke.1001.5.vdb`` (names of one width, sorted
in time order, read by Houdini's and Nuke's sequence parsers as one sequence).
Codes finer than 1/1000 are rounded to 3 decimals in names only.
"""
from __future__ import annotations

import math
import re
from typing import Iterable

MAX_DECIMALS = 3


def frame_decimals(codes: Iterable[float]) -> int:
    """The fewest decimals (0..3) that write every code of ``codes`` exactly."""
    best = 0
    for c in codes:
        c = float(c)
        for d in range(best, MAX_DECIMALS + 1):
            if abs(round(c, d) - c) <= 1e-9 * max(1.0, abs(c)):
                best = d
                break
        else:
            best = MAX_DECIMALS
    return best


def format_frame(code: float, decimals: int = 0, pad: int = 4) -> str:
    """``code`` as a file name's frame number (see the module doc): 1 -> ``0001``,
    1001 -> ``1001``, -3 -> ``-0003``, 1000.5 with 1 decimal -> ``1000.5``."""
    code = float(code)
    if not math.isfinite(code):
        raise ValueError(f"frame number {code} is not finite")
    digits = f"{abs(code):.{decimals}f}"
    whole, dot, frac = digits.partition(".")
    return ("-" if code < 0 and float(digits) != 0 else "") + whole.zfill(pad) + dot + frac


_NUM = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)"
_RANGE = re.compile(rf"^\s*(?P<a>{_NUM})\s*(?:(?::|-|\.\.)\s*(?P<b>{_NUM})\s*"
                    rf"(?:(?::|x|X)\s*(?P<step>{_NUM}))?)?\s*$")


class FrameRange(tuple):
    """(start, end, step) of ``--frames``: inclusive time codes, every ``step``-th."""

    def __new__(cls, start: float, end: float, step: float = 1.0):
        return super().__new__(cls, (float(start), float(end), float(step)))

    start = property(lambda self: self[0])
    end = property(lambda self: self[1])
    step = property(lambda self: self[2])

    def codes(self) -> list[float]:
        return frame_codes(self.start, self.end, self.step)


def parse_frame_range(text: str) -> FrameRange:
    """``"A:B"``, ``"A-B"``, ``"A..B"`` or ``"A"`` (time codes, inclusive, fractional
    allowed: ``1000.5:1001.5``), with a step as ``"A:B:STEP"`` or ``"A-BxSTEP"``
    (every STEP-th frame from A: ``30:48:6`` is 30, 36, 42, 48) -> :class:`FrameRange`.
    ValueError with a clear message otherwise."""
    m = _RANGE.match(text or "")
    if not m:
        raise ValueError(f"{text!r} is not a frame range: expected A:B, A-B, A:B:STEP, A-BxSTEP or A "
                         f"(time codes, e.g. 1:48, 1-48, 30:48:6, 1-48x2, 1001, 1000.5:1001.5)")
    a = float(m.group("a"))
    b = float(m.group("b")) if m.group("b") is not None else a
    step = float(m.group("step")) if m.group("step") is not None else 1.0
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(step)):
        raise ValueError(f"{text!r}: frame numbers must be finite")
    if b < a:
        raise ValueError(f"{text!r}: the end frame {b:g} is before the start frame {a:g}")
    if step <= 0:
        raise ValueError(f"{text!r}: the frame step {step:g} must be > 0")
    return FrameRange(a, b, step)


def frame_codes(a: float, b: float, step: float = 1.0) -> list[float]:
    """The codes a, a+step, a+2·step, ... <= b (an inclusive range from ``a``)."""
    n = int(math.floor((b - a) / step + 1e-9)) + 1
    return [a + k * step for k in range(max(n, 0))]
