"""Fire setups that reach inside instanced prims.

Published assets make repeated components ``instanceable``: everything below
such a prim (the *instance root*) comes from a shared prototype, and USD
ignores every opinion that another layer authors below it. A ``FireFuelAPI``,
a ``fire:*`` attribute or an ignition target below an instance root is thus
silently dropped, and the mesh there cannot take the simulation's
``primvars:fire:ignitionTime`` either.

* :func:`instancing_problems` finds the prim specs of the root layer stack
  with fire opinions that lie below an instance root, and the fuels the asset
  itself put inside instances, and names the root with the fix;
* :func:`deinstance` (``--deinstance``) sets ``instanceable = false`` on those
  roots in the stage's session layer, never in the asset; the output layer
  authors the same opinion (:func:`author_deinstanced`) so that the composed
  result shows the fire;
* :func:`instance_root_of` names the instance root above a prim, for
  :func:`usdfire.stage.author.apply_fuel`.
"""
from __future__ import annotations

from pxr import Sdf, Usd

from usdfire.stage.findings import Finding

FIX = ("make that root not instanceable in the fire layer (over it with instanceable = false), or run "
       "with --deinstance, which authors exactly that in the output layer only")


def instance_root_of(prim: Usd.Prim) -> Usd.Prim | None:
    """The instance root (the ancestor with ``instanceable = true``) above an instance
    proxy, or None for a prim that is not inside an instance."""
    if not prim or not prim.IsInstanceProxy():
        return None
    p = prim
    while p and not p.IsInstance():
        p = p.GetParent()
    return p or None


def _is_fire_spec(spec: Sdf.PrimSpec) -> bool:
    """A prim spec with fire opinions: a Fire* type, FireFuelAPI, or a fire property."""
    if spec.typeName.startswith("Fire"):
        return True
    api = spec.GetInfo("apiSchemas") if spec.HasInfo("apiSchemas") else None
    if api is not None and any(str(a).startswith("Fire") for a in api.GetAddedOrExplicitItems()):
        return True
    return any(name.startswith(("fire:", "primvars:fire:")) for name in spec.properties.keys())


def hidden_fire_opinions(stage: Usd.Stage) -> dict[str, list[str]]:
    """{instance root path: [paths of prim specs below it]} for every prim spec of
    the root layer stack with fire opinions (a Fire* type, FireFuelAPI, ``fire:*``
    properties) that composition ignores because it lies inside an instance."""
    found: dict[str, list[str]] = {}
    if not stage.GetPrototypes():       # no instancing on this stage: nothing can be hidden
        return found
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        specs: list[Sdf.Path] = []
        layer.Traverse(Sdf.Path.absoluteRootPath,
                       lambda path: specs.append(path) if path.IsPrimPath() else None)
        for path in specs:
            if not _is_fire_spec(layer.GetPrimAtPath(path)):
                continue
            prim = stage.GetPrimAtPath(path)
            root = instance_root_of(prim)
            if root is not None:
                found.setdefault(str(root.GetPath()), []).append(str(path))
    return {root: sorted(set(paths)) for root, paths in sorted(found.items())}


def instanced_fuels(stage: Usd.Stage) -> dict[str, list[str]]:
    """{instance root path: [fuel paths]} for prims with FireFuelAPI inside instances
    (the API authored by the asset in the shared prototype): the simulation cannot
    write their ``primvars:fire:ignitionTime``, and a plain traversal skips them."""
    from usdfire import tokens as T

    found: dict[str, list[str]] = {}
    if not stage.GetPrototypes():
        return found
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):
        if prim.IsInstanceProxy() and prim.HasAPI(T.FIRE_FUEL_API):
            found.setdefault(str(instance_root_of(prim).GetPath()), []).append(str(prim.GetPath()))
    return found


def instancing_problems(stage: Usd.Stage) -> list[Finding]:
    """One error per instance root below which the fire setup authors opinions or
    the asset has fuels."""
    out = []
    for root, paths in hidden_fire_opinions(stage).items():
        more = f" (and {len(paths) - 1} more)" if len(paths) > 1 else ""
        out.append(Finding(paths[0], "", f"inside the instance {root} (instanceable = true): USD "
                                         f"ignores the fire setup's opinions here{more}. Fix: {FIX}"))
    for root, paths in instanced_fuels(stage).items():
        more = f" (and {len(paths) - 1} more)" if len(paths) > 1 else ""
        out.append(Finding(paths[0], "apiSchemas", f"a fuel inside the instance {root} (instanceable = "
                                                   f"true){more}: its ignition times cannot be written "
                                                   f"there. Fix: {FIX}"))
    return out


def deinstance(stage: Usd.Stage) -> list[str]:
    """Set ``instanceable = false`` in the session layer on every instance root that
    hides fire opinions or fuels; returns their paths (the asset's layers are not touched)."""
    roots = sorted(set(hidden_fire_opinions(stage)) | set(instanced_fuels(stage)))
    if roots:
        with Usd.EditContext(stage, stage.GetSessionLayer()):
            for root in roots:
                stage.OverridePrim(root).SetInstanceable(False)
    return roots


def author_deinstanced(stage: Usd.Stage, roots) -> None:
    """``over <root> (instanceable = false)`` in ``stage``'s edit target (the output layer)."""
    for root in roots:
        stage.OverridePrim(root).SetInstanceable(False)
