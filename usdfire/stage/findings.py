"""A problem found by a check that :mod:`usdfire.stage.validate` itself calls.

:mod:`usdfire.stage.units` and :mod:`usdfire.stage.instancing` return
:class:`Finding` s (same fields as :class:`usdfire.stage.validate.Problem`) so
that ``validate`` can call them without the modules importing each other;
``validate.check`` turns each into a ``Problem``.
"""
from __future__ import annotations

from typing import NamedTuple


class Finding(NamedTuple):
    path: str              #: prim path, or the layer's file path for layer metadata
    attribute: str         #: attribute/metadata name, or "" for the prim itself
    message: str
    severity: str = "error"   #: "error" or "warning"
