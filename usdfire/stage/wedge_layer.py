"""Wedge layers: ``--vary`` values typed by the FireSimulation attribute's USD
type, checked on the composed stage, and written as a small layer over the
input that holds only the varied opinions.

A wedge layer (``DIR/<wedge>/wedge.usda``)::

    #usda 1.0
    (   subLayers = [@../../scene.usda@]      # the input, by relative path
        upAxis = "Z" metersPerUnit = 0.01 ... # the input's stage metadata, copied:
    )                                         #   stage metadata is read from the root layer only
    over "World" { over "Fire" { float fire:spread:speed = 0.3 } }

Value syntax per type: numbers as Python writes them (``0.05``, ``1e-3``,
``7``), booleans ``true/false/1/0/yes/no/on/off``, tokens and strings bare or
quoted, tuples ``(x, y, z)`` or ``x y z``, arrays ``[a, b, ...]``.
"""
from __future__ import annotations

import difflib
import math
import os
import re
from pathlib import Path

from pxr import Sdf, Usd

import usdfire  # noqa: F401  (schema registered before any stage is opened)
from usdfire.stage.problems import Problem, StageError, errors
from usdfire.stage.query import open_stage, require_simulation
from usdfire.stage.validate import check
from usdfire.value_text import split_values

_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off"}
_INTS = {"int", "uint", "int64", "uint64", "uchar"}
_FLOATS = {"float", "double", "half", "timecode"}


def _strip_quotes(text: str) -> str:
    t = text.strip()
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "'\"":
        return t[1:-1]
    return t


def _number(text: str, kind: str) -> float | int:
    t = text.strip()
    if kind == "int":
        if not re.fullmatch(r"[+-]?\d+", t):
            raise ValueError(f"{text!r} is not an integer")
        return int(t)
    v = float(t)        # ValueError names the text
    if not math.isfinite(v):
        raise ValueError(f"{text!r} is not a finite number")
    return v


def _tuple(text: str, n: int, kind: str) -> tuple:
    t = text.strip()
    if t[:1] in "([" and t[-1:] in ")]":
        t = t[1:-1]
    parts = [p for p in re.split(r"[,\s]+", t.strip()) if p]
    if len(parts) != n:
        raise ValueError(f"{text!r}: expected {n} components, got {len(parts)}")
    return tuple(_number(p, kind) for p in parts)


def _scalar(text: str, scalar: Sdf.ValueTypeName):
    """One element of USD type ``scalar`` from its text."""
    name = str(scalar)
    if name == "bool":
        t = text.strip().lower()
        if t in _TRUE:
            return True
        if t in _FALSE:
            return False
        raise ValueError(f"{text!r} is not a boolean (true/false)")
    if name in _INTS:
        v = _number(text, "int")
        if name.startswith("u") and v < 0:
            raise ValueError(f"{text!r}: {name} cannot be negative")
        return v
    if name in _FLOATS:
        return _number(text, "float")
    if name in ("token", "string"):
        return _strip_quotes(text)
    if name == "asset":
        return Sdf.AssetPath(_strip_quotes(text))
    m = re.fullmatch(r"(?:[a-z]+?)?(?:int)?([234])([fdhi]?)", name)
    if m and not name.startswith(("quat", "matrix")):
        kind = "int" if name.startswith("int") else "float"
        return scalar.type.pythonClass(*_tuple(text, int(m.group(1)), kind))
    raise ValueError(f"values of type {name} cannot be given on the command line")


def parse_value(text: str, type_name: Sdf.ValueTypeName):
    """``text`` as a value of USD type ``type_name`` (arrays as ``[a, b, ...]``)."""
    if not type_name.isArray:
        return _scalar(text, type_name.scalarType)
    t = text.strip()
    if not (t.startswith("[") and t.endswith("]")):
        raise ValueError(f"{text!r}: an array value is written [a, b, ...]")
    inner = t[1:-1].strip()
    items = split_values(inner) if inner else []
    return type_name.type.pythonClass([_scalar(i, type_name.scalarType) for i in items])


def typed_values(stage_path: str | Path, sim_path: str | None,
                 texts: dict[str, list[str]]) -> tuple[str, dict[str, list]]:
    """Type every ``--vary`` value by its FireSimulation attribute; returns the
    simulation prim's path and ``{attr: [values]}``. Unknown attributes, values
    that do not parse, and tokens outside the allowed list are all reported
    together as a ``StageError`` naming the prim, attribute and value."""
    stage = open_stage(stage_path)
    sim = require_simulation(stage, sim_path, ": nothing to vary")
    where = str(sim.GetPath())
    schema_attrs = [n for n in sim.GetPrimDefinition().GetPropertyNames()
                    if sim.GetPrimDefinition().GetSchemaAttributeSpec(n)]
    problems, out = [], {}
    for attr, vals in texts.items():
        a = sim.GetAttribute(attr)
        if not a or not a.IsValid():
            close = difflib.get_close_matches(attr, schema_attrs, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else \
                f"; FireSimulation attributes: {', '.join(schema_attrs)}"
            problems.append(Problem(where, attr, f"FireSimulation has no attribute {attr!r}{hint}"))
            continue
        spec = sim.GetPrimDefinition().GetSchemaAttributeSpec(attr)
        allowed = [str(t) for t in spec.allowedTokens] if spec is not None and spec.allowedTokens else []
        tn = a.GetTypeName()
        typed = []
        for v in vals:
            try:
                val = parse_value(v, tn)
            except ValueError as exc:
                problems.append(Problem(where, attr, f"--vary value {v!r} is not of type {tn}: {exc}"))
                continue
            if allowed and val not in allowed:
                problems.append(Problem(where, attr, f"--vary value {v!r} is not one of {allowed}"))
                continue
            typed.append(val)
        out[attr] = typed
    if problems:
        raise StageError(problems)
    return where, out


def _relative(target: Path, start: Path) -> str:
    rel = os.path.relpath(target, start)
    return rel if rel.startswith(".") else f"./{rel}"


def build_wedge_layer(stage_path: str | Path, layer_path: str | Path, sim_path: str,
                      values: dict[str, object], documentation: str | None = None) -> Sdf.Layer:
    """An anonymous layer that sublayers ``stage_path`` (relative to where it
    will be saved, ``layer_path``), carries the input's stage metadata and holds
    only ``over`` opinions of ``values`` on ``sim_path``."""
    src = Path(stage_path).resolve()
    dst = Path(layer_path).resolve()
    root = Sdf.Layer.FindOrOpen(str(src))
    if root is None:
        raise StageError([Problem(str(src), "", "cannot open the stage's root layer")])
    layer = Sdf.Layer.CreateAnonymous(".usda")
    for key in root.pseudoRoot.ListInfoKeys():          # upAxis, metersPerUnit, time codes, ...
        if key not in ("subLayers", "subLayerOffsets", "comment", "documentation"):
            layer.pseudoRoot.SetInfo(key, root.pseudoRoot.GetInfo(key))
    layer.subLayerPaths.append(_relative(src, dst.parent))
    stage = Usd.Stage.Open(str(src))
    sim = stage.GetPrimAtPath(sim_path)
    spec = Sdf.CreatePrimInLayer(layer, sim_path)       # overs for the path and its parents
    for attr, value in values.items():
        a = sim.GetAttribute(attr)
        aspec = Sdf.AttributeSpec(spec, attr, a.GetTypeName(), Sdf.VariabilityUniform
                                  if a.GetVariability() == Sdf.VariabilityUniform else Sdf.VariabilityVarying)
        aspec.default = value
    layer.documentation = documentation or ("usdfire wedge: " + ", ".join(f"{k} = {v}" for k, v in values.items()))
    return layer


def check_wedge(stage_path: str | Path, layer_path: str | Path, sim_path: str,
                values: dict[str, object], label: str) -> list[Problem]:
    """Errors of the composed wedge (input + varied opinions), prefixed by ``label``."""
    layer = build_wedge_layer(stage_path, layer_path, sim_path, values)
    # resolve the relative sublayer from where the layer will live
    tmp = Sdf.Layer.CreateAnonymous(".usda")
    tmp.TransferContent(layer)
    tmp.subLayerPaths[0] = str(Path(stage_path).resolve())
    stage = Usd.Stage.Open(tmp)
    return [Problem(p.path, p.attribute, f"wedge {label}: {p.message}", p.severity)
            for p in errors(check(stage, sim_path))]


def write_wedge_layer(stage_path: str | Path, layer_path: str | Path, sim_path: str,
                      values: dict[str, object], documentation: str | None = None) -> Path:
    """Write the wedge layer atomically (temporary name, then rename); returns its path.
    ``documentation``: the layer's documentation string (default: the values)."""
    dst = Path(layer_path).resolve()
    if dst == Path(stage_path).resolve():
        raise ValueError(f"wedge layer {dst} would overwrite the input layer")
    dst.parent.mkdir(parents=True, exist_ok=True)
    layer = build_wedge_layer(stage_path, dst, sim_path, values, documentation)
    tmp = dst.with_name(f".{dst.stem}.tmp{os.getpid()}{dst.suffix}")
    if not layer.Export(str(tmp)):
        raise OSError(f"could not write {tmp}")
    os.replace(tmp, dst)
    return dst
