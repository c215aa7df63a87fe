"""The message of every finding constructed while the test suite runs (this process).

``tests/conftest.py`` installs the record and orders the catalogue's test
(``tests/test_messages.py``) after all others; that test reads :data:`SEEN`
and :data:`FULL_RUN`. A module of its own because ``conftest`` names more than
one module in this tree.
"""
from __future__ import annotations

from pathlib import Path

from usdfire.stage.problems import Problem

#: the message of every Problem constructed so far
SEEN: set[str] = set()
#: whether this session collected every test module (then every catalogued
#: message must have been seen)
FULL_RUN = {"value": False}
CATALOGUE_TEST = "test_messages.py"


def install() -> None:
    """Record every Problem's message from now on (idempotent)."""
    if getattr(Problem.__init__, "_records", False):
        return
    original = Problem.__init__

    def recording_init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        SEEN.add(self.message)
    recording_init._records = True
    Problem.__init__ = recording_init


def order_and_note(config, items, tests: Path) -> None:
    items.sort(key=lambda it: Path(str(it.fspath)).name == CATALOGUE_TEST)
    every = {p for p in tests.rglob("test_*.py") if "__pycache__" not in p.parts}
    collected = {Path(str(it.fspath)) for it in items}
    FULL_RUN["value"] = not config.option.keyword and every <= collected


def note(message: str) -> None:
    """Record a catalogued message a test produced through an API that raises it
    (a ``ValueError``) rather than as a finding."""
    SEEN.add(message)
