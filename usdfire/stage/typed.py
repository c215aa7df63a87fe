"""Typed reads of ``fire:*`` properties: the schema's declared type, checked before use.

A property authored with another type (a ``string fire:fuel:density``, a
``double[] fire:points``, an attribute where the schema has a relationship) is a
:class:`Problem` naming the prim, the property, the type found and the type
expected; so is a time-sampled setting the solvers cannot animate. Only after
:func:`property_problems` has found nothing does :func:`get` convert a value
to plain Python/numpy.

Type families are compared, not exact names: a ``double`` where the schema says
``float``, or a ``vector3f`` where it says ``point3f``, is the same kind of value
and is accepted.
"""
from __future__ import annotations

import functools

import numpy as np
from pxr import Sdf, Usd, UsdGeom

import usdfire  # noqa: F401  (schema registered)
from usdfire import tokens as T
from usdfire.stage.problems import Problem

#: type family of each USD value type name usdfire may meet
_FAMILIES = {
    "real": ("half", "float", "double"),
    "int": ("int", "int64", "uint", "uint64", "uchar"),
    "bool": ("bool",),
    "token": ("token", "string"),
    "asset": ("asset",),
    "int3": ("int3",),
    "vec3": ("float3", "double3", "half3", "point3f", "point3d", "point3h", "vector3f", "vector3d",
             "vector3h", "normal3f", "normal3d", "color3f", "color3d", "color3h"),
    "int[]": ("int[]", "int64[]", "uint[]"),
}
_FAMILIES["real[]"] = tuple(f"{t}[]" for t in _FAMILIES["real"])
_FAMILIES["vec3[]"] = tuple(f"{t}[]" for t in _FAMILIES["vec3"])
_FAMILY_OF = {name: fam for fam, names in _FAMILIES.items() for name in names}

#: the only fire:* attributes whose time samples the solvers follow (b_i(t) of a wind)
ANIMATABLE = frozenset({T.WIND_SPEED})
#: per-vertex fuel primvars (float[]; constant, vertex or varying; may be indexed)
FUEL_PRIMVARS = (T.PRIMVAR_FUEL_DENSITY, T.PRIMVAR_OXYGEN)
#: primvars usdfire writes on an over of a fuel (an input may hold them from an earlier run)
_OUTPUT_PRIMVARS = (T.PRIMVAR_IGNITION_TIME,)


def family(type_name) -> str:
    """The family ("real", "vec3[]", ...) of an Sdf value type name, or its own name."""
    name = str(type_name)
    return _FAMILY_OF.get(name, name)


@functools.lru_cache(maxsize=None)
def _schema_types(schema: str, applied: bool) -> dict[str, str]:
    reg = Usd.SchemaRegistry()
    defn = reg.FindAppliedAPIPrimDefinition(schema) if applied else reg.FindConcretePrimDefinition(schema)
    out = {}
    for name in defn.GetPropertyNames():
        if not name.startswith("fire:"):
            continue
        spec = defn.GetSchemaAttributeSpec(name)
        out[name] = str(spec.typeName) if spec else "rel"
    return out


def expected_types(prim: Usd.Prim) -> dict[str, str]:
    """Property name -> declared type ("rel" for relationships) for the usdFire schemas on ``prim``."""
    out: dict[str, str] = {}
    kind = prim.GetTypeName()
    if kind in (T.FIRE_SIMULATION, T.FIRE_IGNITION, T.FIRE_WIND):
        out.update(_schema_types(kind, False))
    if prim.HasAPI(T.FIRE_FUEL_API):
        out.update(_schema_types(T.FIRE_FUEL_API, True))
        out.update({pv: "float[]" for pv in FUEL_PRIMVARS})
        out.update({f"{pv}:indices": "int[]" for pv in FUEL_PRIMVARS})
    return out


def property_problems(prim: Usd.Prim) -> list[Problem]:
    """Wrong kinds and types, and time samples where none are followed, on ``prim``'s fire:* properties."""
    path = str(prim.GetPath())
    expected = expected_types(prim)
    out = []
    for prop in prim.GetAuthoredProperties():
        name = prop.GetName()
        if not (name.startswith("fire:") or name.startswith("primvars:fire:")):
            continue
        want = expected.get(name)
        if want is None:
            if expected and name.startswith("fire:"):
                out.append(Problem(path, name, "not a usdFire property of this prim (misspelt?); ignored",
                                   "warning"))
            continue
        is_rel = _authored_as_relationship(prop)
        if want == "rel" or is_rel:
            if (want == "rel") != is_rel:
                found = "a relationship" if is_rel else f"an attribute ({_spec_type(prop)})"
                wanted = "a relationship" if want == "rel" else f"an attribute of type {want}"
                out.append(Problem(path, name, f"authored as {found}; expected {wanted}"))
            continue
        found = _authored_type(prop) if isinstance(prop, Usd.Attribute) else _spec_type(prop)
        if family(found) != family(want):
            out.append(Problem(path, name, f"authored as {found or 'an untyped attribute'}; "
                                           f"expected {want}"))
            continue
        n = prop.GetNumTimeSamples()
        if n and name not in ANIMATABLE and not name.endswith(":indices"):
            out.append(Problem(path, name, f"has {n} time sample(s), but usdfire reads this setting once "
                                           f"per run; author one default value (only "
                                           f"{', '.join(sorted(ANIMATABLE))} may be animated)"))
        elif n and name.endswith(":indices"):
            out.append(Problem(path, name, f"has {n} time sample(s); the indices must not be animated"))
    return out


def _authored_as_relationship(prop: Usd.Property) -> bool:
    """Whether the layers author ``prop`` as a relationship (the schema's kind wins in the
    composed object, so the specs are asked)."""
    try:
        specs = prop.GetPropertyStack(Usd.TimeCode.Default())
    except Exception:  # noqa: BLE001
        specs = []
    if specs:
        return isinstance(specs[0], Sdf.RelationshipSpec)
    return isinstance(prop, Usd.Relationship)


def _authored_type(attr: Usd.Attribute) -> str:
    """The value type the layers author (the strongest spec that differs from the composed one wins).

    For a schema property ``Usd.Attribute.GetTypeName`` reports the schema's type
    whatever a layer says, so the specs themselves are asked.
    """
    composed = str(attr.GetTypeName())
    try:
        specs = attr.GetPropertyStack(Usd.TimeCode.Default())
    except Exception:  # noqa: BLE001 - a composition error: report the composed type
        return composed
    for spec in specs:
        t = str(getattr(spec, "typeName", "") or "")
        if t and family(t) != family(composed):
            return t
    return composed


def _spec_type(prop: Usd.Property) -> str:
    specs = prop.GetPropertyStack(Usd.TimeCode.Default())
    return str(getattr(specs[0], "typeName", "")) if specs else ""


def samples(attr: Usd.Attribute) -> list[tuple[float | None, object]]:
    """Every authored value of ``attr``: (None, default) if a default is authored, then (time, value)."""
    if not attr:
        return []
    out = []
    if attr.GetResolveInfo(Usd.TimeCode.Default()).GetSource() == Usd.ResolveInfoSourceDefault:
        out.append((None, attr.Get(Usd.TimeCode.Default())))
    out += [(float(t), attr.Get(t)) for t in attr.GetTimeSamples()]
    return [(t, v) for t, v in out if v is not None]


def convert(want_family: str, v):
    """``v`` as the Python/numpy value of its type family (float, int, bool, str, arrays)."""
    if v is None:
        return None
    if want_family == "real":
        return float(v)
    if want_family == "int":
        return int(v)
    if want_family == "bool":
        return bool(v)
    if want_family == "token":
        return str(v)
    if want_family == "asset":
        return v
    if want_family in ("int3", "vec3"):
        return np.asarray(list(v), dtype=np.float64 if want_family == "vec3" else np.int64)
    if want_family in ("real[]", "vec3[]", "int[]"):
        a = np.asarray(v, dtype=np.int64 if want_family == "int[]" else np.float64)
        return a.reshape(-1, 3) if want_family == "vec3[]" else a.reshape(-1)
    return v


def get(prim: Usd.Prim, name: str, time=Usd.TimeCode.Default(), fallback=True):
    """The value of ``name`` converted to Python/numpy by the schema's type; None when absent.

    ``fallback``: an attribute with no authored value gives the schema fallback
    (as ``Usd.Attribute.Get`` does). Call only after :func:`property_problems`
    found no error for this property.
    """
    attr = prim.GetAttribute(name)
    if not attr or (not fallback and not attr.HasAuthoredValue()):
        return None
    want = expected_types(prim).get(name, str(attr.GetTypeName()))
    return convert(family(want), attr.Get(time))


def flattened_primvar(prim: Usd.Prim, name: str, time=Usd.TimeCode.Default()):
    """(values, interpolation) of an authored primvar, indices applied (``ComputeFlattened``)."""
    pv = UsdGeom.Primvar(prim.GetAttribute(name))
    vals = pv.ComputeFlattened(time)
    return (None if vals is None else np.asarray(vals, dtype=np.float64).reshape(-1)), pv.GetInterpolation()
