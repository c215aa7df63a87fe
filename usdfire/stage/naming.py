"""The ``fire:source`` relationship from per-fuel output prims back to their fuel.

The output names themselves (``Fronts/<name>``, ``Burn/<name>``, from the
fuel's full path) are made by :mod:`usdfire.output_names`, re-exported here;
:class:`usdfire.stage.write.UsdSink` authors ``fire:source`` on each such prim
when it defines it, and readers (the renderer) follow it with :func:`source_of`
instead of parsing names.
"""
from __future__ import annotations

from pxr import Sdf, Usd

from usdfire.output_names import (SOURCE_REL, burn_path, front_points_path, fronts_path,  # noqa: F401
                                  output_name, output_sources)
from usdfire.stage.query import relationship_targets


def link_source(prim: Usd.Prim, fuel_path: str) -> None:
    """Author ``fire:source`` on an output prim, targeting ``fuel_path``."""
    prim.CreateRelationship(SOURCE_REL, custom=True).SetTargets([Sdf.Path(fuel_path)])


def source_of(prim: Usd.Prim) -> Usd.Prim | None:
    """The fuel prim an output prim was made from (its ``fire:source`` target), or None."""
    targets = relationship_targets(prim, SOURCE_REL)
    if not targets:
        return None
    fuel = prim.GetStage().GetPrimAtPath(targets[0])
    return fuel if fuel else None
