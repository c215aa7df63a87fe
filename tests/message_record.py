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
    """Put the catalogue's test last; a run is whole when pytest was asked for the whole
    test folder (no file, test or keyword selected)."""
    items.sort(key=lambda it: Path(str(it.fspath)).name == CATALOGUE_TEST)
    asked = {Path(a.split("::")[0]).resolve() for a in (config.args or [str(tests)])}
    FULL_RUN["value"] = not config.option.keyword and asked <= {tests.resolve(), tests.parent.resolve()}


def note(message: str) -> None:
    """Record a catalogued message a test produced through an API that raises it
    (a ``ValueError``) rather than as a finding."""
    SEEN.add(message)
