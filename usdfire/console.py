"""How the command line prints Python warnings: one line each, no source line.

Python's default ``showwarning`` prints the file, the line number and the line
of source that raised the warning (``m, Pw = mesh_shape(...)``), which means
nothing to a TD. Inside :func:`one_line_warnings` each warning is printed as
``warning: <message>`` on one line.
"""
from __future__ import annotations

import contextlib
import warnings


def format_warning(message, category) -> str:
    """``warning: <message>`` (the category only when it is a library's own warning class)."""
    text = " ".join(str(message).split())
    generic = category in (UserWarning, RuntimeWarning) or category.__module__.startswith(("usdfire", "render"))
    return f"warning: {text}" if generic else f"warning: {text} ({category.__name__})"


@contextlib.contextmanager
def one_line_warnings():
    """While inside, Python warnings are formatted as :func:`format_warning` lines.

    Only the formatting changes (``warnings.formatwarning``): which warnings show
    and how often stays with the filters (Python's default shows each once per
    place), and a caller recording warnings (``catch_warnings(record=True)``)
    still records them."""
    before = warnings.formatwarning
    warnings.formatwarning = lambda message, category, *_a, **_k: format_warning(message, category) + "\n"
    try:
        yield
    finally:
        warnings.formatwarning = before
