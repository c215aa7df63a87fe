"""The one reader of the ``fire:look:*`` attributes (:class:`usdfire.model.Look`).

Its own module so that the validation pass and the stage reader both use it
without importing each other.
"""
from __future__ import annotations

import numpy as np
from pxr import Usd

from usdfire import ranges
from usdfire import tokens as T
from usdfire.model import Look
from usdfire.stage.query import schema_fallback


def _authored(prim: Usd.Prim | None, name: str):
    attr = prim.GetAttribute(name) if prim is not None else None
    return attr.Get() if attr and attr.HasAuthoredValue() else None


def _value(prim: Usd.Prim | None, name: str):
    v = _authored(prim, name)
    return schema_fallback(name) if v is None else v


def look_problems(prim: Usd.Prim | None, *, order: bool, with_ranges: bool,
                  skip=frozenset()) -> list[tuple[str, str]]:
    """(attribute, message) for each ``fire:look:*`` attribute of ``prim`` that does not make
    a look, at most one per attribute; the one check of the look.

    Colours finite and >= 0; thresholds finite and > 0; as many colours as thresholds
    (at least one); with ``order``, authored thresholds strictly decreasing (innermost
    first, as the schema says: the validation pass; the renderer sorts them); with
    ``with_ranges``, the scalars through :func:`usdfire.ranges.violation` (the
    validation pass checks those with every other setting). ``skip``: attributes
    already reported (wrong type), left out.
    """
    out = []
    colors = None if T.LOOK_LAYER_COLORS in skip else _authored(prim, T.LOOK_LAYER_COLORS)
    thr = None if T.LOOK_LAYER_THRESHOLDS in skip else _authored(prim, T.LOOK_LAYER_THRESHOLDS)
    colors = None if colors is None else np.asarray(colors, dtype=np.float64).reshape(-1, 3)
    thr = None if thr is None else np.asarray(thr, dtype=np.float64).reshape(-1)
    if colors is not None and not np.all(np.isfinite(colors)):
        out.append((T.LOOK_LAYER_COLORS, "non-finite colour (NaN/inf)"))
    elif colors is not None and np.any(colors < 0):
        out.append((T.LOOK_LAYER_COLORS, f"negative colour component {float(colors.min())}"))
    if thr is not None and not np.all(np.isfinite(thr)):
        out.append((T.LOOK_LAYER_THRESHOLDS, "non-finite threshold (NaN/inf)"))
    elif not out and colors is not None and (thr is not None or T.LOOK_LAYER_THRESHOLDS not in skip):
        n_thr = len(thr) if thr is not None else np.asarray(_value(None, T.LOOK_LAYER_THRESHOLDS)).size
        if len(colors) != n_thr or n_thr == 0:
            why = "" if thr is not None else " (no layerThresholds authored)"
            out.append((T.LOOK_LAYER_THRESHOLDS if thr is not None else T.LOOK_LAYER_COLORS,
                        f"{n_thr} thresholds for {len(colors)} colours of {T.LOOK_LAYER_COLORS} (need the same, >= 1){why}"))
    if thr is not None and not any(a == T.LOOK_LAYER_THRESHOLDS for a, _ in out):
        if thr.size == 0 or np.any(thr <= 0) or (order and np.any(np.diff(thr) >= 0)):
            rule = "> 0 and strictly decreasing (innermost first)" if order else "> 0 (at least one)"
            out.append((T.LOOK_LAYER_THRESHOLDS, f"value {thr.tolist()} must be {rule}"))
    if with_ranges:
        for name in (T.LOOK_ISOVALUE, T.LOOK_INTENSITY, T.LOOK_EXPOSURE):
            v = None if name in skip else _authored(prim, name)
            broken = None if v is None else ranges.violation(name, v)
            if broken:
                out.append((name, f"value {v!r} {broken}"))
    return out


def read_look(prim: Usd.Prim | None, *, validate: bool = True) -> Look:
    """``fire:look:*`` of a prim -> :class:`Look`: the one reader of the look attributes.

    ``prim`` is a FireSimulation prim, or any prim (the renderer passes the parent of
    a ``Flames`` curve); an attribute without an authored value takes the
    FireSimulation schema fallback, and ``None`` gives all the fallbacks. Thresholds
    are sorted innermost (highest) first; colours keep their order (innermost first,
    as the schema says). Thresholds authored without colours take the fallback
    colours, repeated or cut to their count. With ``validate``, the first of
    :func:`look_problems` raises ValueError naming the prim, the attribute and the
    value. The look is dimensionless: no unit conversion.
    """
    where = str(prim.GetPath()) if prim is not None else "FireSimulation fallbacks"
    if validate:
        found = look_problems(prim, order=False, with_ranges=True)
        if found:
            raise ValueError(f"{where}: {found[0][0]}: {found[0][1]}")
    th = np.asarray(_value(prim, T.LOOK_LAYER_THRESHOLDS), dtype=np.float64)
    col = _authored(prim, T.LOOK_LAYER_COLORS)
    if col is None:
        fallback = np.asarray(schema_fallback(T.LOOK_LAYER_COLORS), dtype=np.float64)
        col = np.resize(fallback.reshape(-1, 3), (th.size, 3))
    return Look(isovalue=float(_value(prim, T.LOOK_ISOVALUE)),
                layer_colors=np.asarray(col, dtype=np.float64).reshape(-1, 3),
                layer_thresholds=np.sort(th)[::-1].copy(),   # innermost (highest) first
                intensity=float(_value(prim, T.LOOK_INTENSITY)),
                exposure=float(_value(prim, T.LOOK_EXPOSURE)))
