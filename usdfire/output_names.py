"""Output prim names for per-fuel results (plain Python: the solvers use it).

Published assets name every mesh alike (``.../King/Geom/Render``,
``.../Queen/Geom/Render``), so a fuel's leaf name cannot name its outputs. The
rule, stable (it depends on the fuel's own path only, never on which other
fuels take part) and collision-free:

* the fuel's absolute prim path, without the leading ``/``, with its
  components joined by ``__`` (two underscores):
  ``/Set/King/Geom/Render`` -> ``Set__King__Geom__Render``;
* when a component starts or ends with ``_`` or holds ``__`` (the join would be
  ambiguous), or the result is not a valid prim name, the name is made valid
  (every character that cannot be in one becomes ``_``) and ``_h`` plus the
  first 8 hex digits of the SHA-1 of the full path are appended:
  ``/World/my__mesh`` -> ``World__my__mesh_h6d484737``.

Every output prim made this way (``<sim>/Fronts/<name>``, ``<sim>/Burn/<name>``,
``<sim>/FrontPoints/<name>``) also gets a relationship ``fire:source`` whose
target is the fuel, so tools and the renderer find the pair without parsing
names: :mod:`usdfire.stage.naming` authors and follows it. This module has no
``pxr`` and no I/O, so the solvers can name their outputs with it.
"""
from __future__ import annotations

import hashlib
import re

#: relationship on each per-fuel output prim, targeting the fuel prim
SOURCE_REL = "fire:source"
_SEP = "__"


def output_name(fuel_path: str, fallback: str = "") -> str:
    """The output prim name of the fuel at ``fuel_path`` (see the module doc).

    ``fallback`` (a plain prim name) is used only when ``fuel_path`` is empty
    (solver inputs built in memory, without a stage).
    """
    text = str(fuel_path).strip()
    if not text:
        if not fallback:
            raise ValueError("output_name: a fuel needs a prim path (or a fallback name)")
        text = "/" + fallback
    if not text.startswith("/"):
        raise ValueError(f"output_name: {fuel_path!r} is not an absolute prim path")
    parts = [p for p in text.split("/") if p]
    if not parts:
        raise ValueError(f"output_name: {fuel_path!r} names no prim")
    name = _SEP.join(parts)
    ambiguous = any(p.startswith("_") or p.endswith("_") or _SEP in p for p in parts)
    if ambiguous or not name.isidentifier():
        digest = hashlib.sha1(text.encode("utf-8")).hexdigest()[:8]
        name = re.sub(r"\W", "_", name) + f"_h{digest}"
        if not name[0].isidentifier():
            name = "_" + name
    return name


def fronts_path(fuel_path: str, fallback: str = "") -> str:
    """``Fronts/<name>``, relative to the simulation prim."""
    return f"Fronts/{output_name(fuel_path, fallback)}"


def burn_path(fuel_path: str, fallback: str = "") -> str:
    """``Burn/<name>``, relative to the simulation prim."""
    return f"Burn/{output_name(fuel_path, fallback)}"


def front_points_path(fuel_path: str, fallback: str = "") -> str:
    """``FrontPoints/<name>``, relative to the simulation prim."""
    return f"FrontPoints/{output_name(fuel_path, fallback)}"


def output_sources(fuel_paths) -> dict[str, str]:
    """{relative output path: fuel path} for every per-fuel output of these fuels.

    Raises ValueError naming both fuels if two paths give the same name (only
    possible with a forged hash suffix).
    """
    out: dict[str, str] = {}
    seen: dict[str, str] = {}
    for fuel in fuel_paths:
        name = output_name(fuel)
        if name in seen and seen[name] != fuel:
            raise ValueError(f"fuels {seen[name]} and {fuel} both give the output name {name!r}")
        seen[name] = fuel
        for rel in (fronts_path(fuel), burn_path(fuel), front_points_path(fuel)):
            out[rel] = fuel
    return out
