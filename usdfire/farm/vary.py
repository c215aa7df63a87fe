"""``--vary ATTR=v1,v2,...`` text -> (attribute, value texts); the Cartesian
product of several ``--vary``; wedge names.

Only the text is handled here; the values are typed by the attribute's USD
type in :mod:`usdfire.stage.wedge_layer`. Values are separated by commas
outside brackets, so tuple and array values keep theirs:
``fire:wind:direction=(1,0,0),(0,0,1)`` is two values, as is
``fire:look:layerThresholds=[16,8,4],[12,6,3]``.
"""
from __future__ import annotations

import itertools
import re
from dataclasses import dataclass

from usdfire.value_text import split_values

@dataclass(frozen=True)
class Vary:
    """One ``--vary``: the attribute name and its value texts, in the order given."""

    attr: str
    texts: tuple[str, ...]


def parse_vary(text: str) -> Vary:
    """``"fire:spread:speed=0.05,0.2"`` -> ``Vary("fire:spread:speed", ("0.05", "0.2"))``."""
    attr, eq, values = text.partition("=")
    attr = attr.strip()
    if not eq or not attr:
        raise ValueError(f"--vary {text!r}: expected ATTR=v1,v2,... (e.g. fire:spread:speed=0.05,0.2)")
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(:[A-Za-z_][A-Za-z0-9_]*)*", attr):
        raise ValueError(f"--vary {text!r}: {attr!r} is not a USD attribute name")
    try:
        texts = split_values(values)
    except ValueError as exc:
        raise ValueError(f"--vary {text!r}: {exc}") from exc
    if any(not t for t in texts):
        raise ValueError(f"--vary {text!r}: empty value in the list")
    if len(set(texts)) != len(texts):
        raise ValueError(f"--vary {text!r}: a value is listed twice")
    return Vary(attr, tuple(texts))


def parse_varies(texts: list[str]) -> list[Vary]:
    """Several ``--vary``; an attribute may be varied only once."""
    varies = [parse_vary(t) for t in texts]
    names = [v.attr for v in varies]
    for n in names:
        if names.count(n) > 1:
            raise ValueError(f"--vary {n} given more than once; list all its values in one --vary")
    if not varies:
        raise ValueError("wedge: at least one --vary ATTR=v1,v2,... is needed")
    return varies


def product(varies: list[Vary]) -> list[dict[str, str]]:
    """The Cartesian product: one ``{attr: value text}`` per wedge, the first
    ``--vary`` varying slowest."""
    return [dict(zip([v.attr for v in varies], combo))
            for combo in itertools.product(*[v.texts for v in varies])]


def _short(attr: str) -> str:
    return attr[5:] if attr.startswith("fire:") else attr


def _safe(text: str) -> str:
    s = re.sub(r"[^A-Za-z0-9.+-]+", "_", text.strip()).strip("_")
    return s or "x"


def wedge_name(index: int, values: dict[str, str], width: int = 2) -> str:
    """A folder name that says what the wedge is: ``w01_spread.speed-0.2_seed-3``."""
    parts = [f"{_safe(_short(a).replace(':', '.'))}-{_safe(v)}" for a, v in values.items()]
    return f"w{index:0{width}d}_" + "_".join(parts)
