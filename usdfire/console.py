"""How the command line prints Python warnings: one line each, no source line.

Python's default ``showwarning`` prints the file, the line number and the line
of source that raised the warning (``m, Pw = mesh_shape(...)``), which means
nothing to a TD. Inside :func:`one_line_warnings` each warning is printed once
as ``warning: <message>`` to stderr.
"""
from __future__ import annotations

import contextlib
import sys
import warnings


def format_warning(message, category) -> str:
    """``warning: <message>`` (the category only when it is a library's own warning class)."""
    text = " ".join(str(message).split())
    generic = category in (UserWarning, RuntimeWarning) or category.__module__.startswith(("usdfire", "render"))
    return f"warning: {text}" if generic else f"warning: {text} ({category.__name__})"


@contextlib.contextmanager
def one_line_warnings():
    """Print each distinct Python warning once, on one line, while inside."""
    seen: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = format_warning(message, category)
        if text not in seen:
            seen.add(text)
            print(text, file=file or sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield
