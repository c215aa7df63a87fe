"""Value lists as written on a command line: commas outside brackets separate values.

Plain text, shared by the ``--vary`` parser (:mod:`usdfire.farm.vary`) and the
typing of array values (:mod:`usdfire.stage.wedge_layer`), so that neither
package imports the other.
"""
from __future__ import annotations

_OPEN, _CLOSE = "([{", ")]}"


def split_values(text: str) -> list[str]:
    """Split on commas that are not inside (), [] or {}; ``ValueError`` on unbalanced brackets."""
    out, depth, cur = [], 0, []
    for ch in text:
        if ch in _OPEN:
            depth += 1
        elif ch in _CLOSE:
            depth -= 1
            if depth < 0:
                raise ValueError(f"unbalanced {ch!r} in {text!r}")
        if ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
        else:
            cur.append(ch)
    if depth != 0:
        raise ValueError(f"unclosed bracket in {text!r}")
    out.append("".join(cur).strip())
    return out
