"""The one reader of the ``fire:look:*`` attributes (:class:`usdfire.model.Look`).

Its own module so that the validation pass and the stage reader both use it
without importing each other.
"""
from __future__ import annotations

import numpy as np
from pxr import Usd

from usdfire import tokens as T
from usdfire.model import Look


def read_look(prim: Usd.Prim | None, *, validate: bool = True) -> Look:
    """``fire:look:*`` of a prim -> :class:`Look`: the one reader of the look attributes.

    ``prim`` is a FireSimulation prim, or any prim (the renderer passes the parent of
    a ``Flames`` curve); an attribute without an authored value takes the
    FireSimulation schema fallback, and ``None`` gives all the fallbacks. Thresholds
    are sorted innermost (highest) first; colours keep their order (innermost first,
    as the schema says). Thresholds authored without colours take the fallback
    colours, repeated or cut to their count. With ``validate``, a colour count that
    differs from the threshold count and the values :meth:`Look.validate` rejects
    raise ValueError naming the prim, the attribute and the value. The look is
    dimensionless: no unit conversion.
    """
    defn = Usd.SchemaRegistry().FindConcretePrimDefinition(T.FIRE_SIMULATION)
    where = str(prim.GetPath()) if prim is not None else "FireSimulation fallbacks"

    def authored(name):
        attr = prim.GetAttribute(name) if prim is not None else None
        return attr.Get() if attr and attr.HasAuthoredValue() else None

    def value(name):
        v = authored(name)
        return defn.GetAttributeFallbackValue(name) if v is None else v

    th_authored = authored(T.LOOK_LAYER_THRESHOLDS) is not None
    th = np.asarray(value(T.LOOK_LAYER_THRESHOLDS), dtype=np.float64)
    col = authored(T.LOOK_LAYER_COLORS)
    if col is None:
        fallback = np.asarray(defn.GetAttributeFallbackValue(T.LOOK_LAYER_COLORS), dtype=np.float64)
        col = np.resize(fallback.reshape(-1, 3), (th.size, 3))
    col = np.asarray(col, dtype=np.float64).reshape(-1, 3)
    if validate and col.shape[0] != th.size:
        why = "" if th_authored else " (no layerThresholds authored)"
        raise ValueError(f"{where}: {T.LOOK_LAYER_COLORS} has {col.shape[0]} colours but "
                         f"{T.LOOK_LAYER_THRESHOLDS} has {th.size} values{why}")
    look = Look(isovalue=float(value(T.LOOK_ISOVALUE)),
                layer_colors=col,
                layer_thresholds=np.sort(th)[::-1].copy(),   # innermost (highest) first
                intensity=float(value(T.LOOK_INTENSITY)),
                exposure=float(value(T.LOOK_EXPOSURE)))
    if validate:
        look.validate(where)
    return look
