"""Units and axes of a fire layer against the asset under it.

USD reads ``metersPerUnit`` and ``upAxis`` from the root layer of a stage only.
A fire setup made as a new layer that sublayers (or references) an asset, and
that does not repeat those two values, gets USD's fallbacks (0.01 m per unit,
Y up) whatever the asset says: a metre asset would be simulated as if it were
in centimetres (flames 100× too long, spread 100× too fast), a Z-up asset would
burn sideways. :func:`units_problems` makes that an error naming both values
and the one-line fix; :func:`usdfire.stage.author.new_fire_layer` makes a layer
that has them right.

Rules (``key`` is ``metersPerUnit`` or ``upAxis``):

* the root layer authors no ``key`` and another layer the stage uses (a
  sublayer, a reference, a payload) authors a value other than USD's
  fallback: **error**, naming that layer and its value (when every layer
  beneath authors the fallback's value, the stage is right as it is);
* the root layer authors ``key`` and a layer the stage uses authors a
  different value: **warning** (USD does not rescale or rotate what a
  reference brings in; the simulation runs in the stage's units).
"""
from __future__ import annotations

from pxr import Sdf, Usd, UsdGeom

from usdfire.stage.findings import Finding

#: (metadata key, USD's fallback when no root layer authors it)
KEYS = (("metersPerUnit", float(UsdGeom.LinearUnits.centimeters)),
        ("upAxis", str(UsdGeom.GetFallbackUpAxis())))


def _info(layer: Sdf.Layer, key: str):
    root = layer.pseudoRoot
    return root.GetInfo(key) if root.HasInfo(key) else None


def _name(layer: Sdf.Layer) -> str:
    return layer.realPath or layer.identifier


def _fmt(value) -> str:
    return f'"{value}"' if isinstance(value, str) else f"{value:g}"


def _same(a, b) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return abs(float(a) - float(b)) <= 1e-12 * max(abs(float(a)), abs(float(b)))


def units_problems(stage: Usd.Stage) -> list[Finding]:
    """Errors/warnings for ``metersPerUnit``/``upAxis`` left to USD's fallback, or
    disagreeing with what the layers under the root layer author."""
    root = stage.GetRootLayer()
    where = _name(root)
    # the root's sublayers first (in strength order), then the referenced layers by name
    stack = [layer for layer in stage.GetLayerStack(includeSessionLayers=False) if layer != root]
    used = sorted((layer for layer in stage.GetUsedLayers() if layer not in stack), key=_name)
    others = [layer for layer in stack + used
              if layer != root and layer != stage.GetSessionLayer() and not layer.anonymous]
    out = []
    for key, fallback in KEYS:
        own = _info(root, key)
        found = [(layer, _info(layer, key)) for layer in others]
        found = [(layer, v) for layer, v in found if v is not None]
        differ = [(layer, v) for layer, v in found if not _same(v, fallback)]
        if own is None and differ:     # a fallback that agrees with every layer beneath is right
            layer, value = differ[0]
            more = f" (and {len(differ) - 1} more layer(s))" if len(differ) > 1 else ""
            out.append(Finding(where, key,
                               f"the root layer authors no {key}, so USD uses its fallback "
                               f"{_fmt(fallback)}, but {_name(layer)} under it authors {key} = "
                               f"{_fmt(value)}{more}. Fix: add {key} = {_fmt(value)} to the root layer's "
                               "metadata (usdfire.stage.author.new_fire_layer(path, over=asset) "
                               "copies it)"))
        elif own is not None:
            for layer, value in found:
                if not _same(value, own):
                    out.append(Finding(where, key,
                                       f"the stage has {key} = {_fmt(own)} but {_name(layer)} authors "
                                       f"{_fmt(value)}; USD does not rescale or rotate referenced "
                                       "layers, so that part is simulated in the stage's units",
                                       "warning"))
                    break
    return out
