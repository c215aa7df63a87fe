"""The message catalogue (docs/messages.md) against the code and the test suite.

* the committed catalogue is the one :mod:`usdfire.messages` generates from the code;
* every finding the code constructs has its text in the call, or is one of the
  few built elsewhere that the catalogue lists by hand;
* every message the suite saw (``message_record.SEEN``: every ``Problem``
  constructed in this process) matches a catalogued template;
* on a run of the whole suite, every catalogued template was produced by some test.

Collected last (``conftest.pytest_collection_modifyitems``) so it sees what the
others produced. Exact matching of templates: ``{…}`` stands for any text.
"""
from __future__ import annotations

from pathlib import Path

import pytest

import message_record
from usdfire import messages as M

ROOT = Path(__file__).resolve().parent.parent


def test_the_committed_catalogue_is_generated_from_the_code():
    assert (ROOT / "docs" / "messages.md").read_text() == M.render(), \
        "docs/messages.md is stale: run `.venv/bin/python -m usdfire.messages > docs/messages.md`"


def test_every_finding_the_code_builds_is_catalogued():
    assert M.built_expressions() == sorted(M.BUILT_EXPRESSIONS)


def test_a_template_matches_its_own_messages():
    e = M.Entry("value {…} must be finite and >= {…}", "error", "", "m:f", "")
    assert e.matches("value nan must be finite and >= 0")
    assert not e.matches("value nan must be finite")
    assert M.match("target /A/b does not exist; did you mean /A/c?").template.endswith("did you mean {…}?")


def test_every_message_the_suite_saw_is_catalogued():
    entries = M.catalogue()
    unknown = sorted(m for m in message_record.SEEN if M.match(m, entries) is None)
    assert not unknown, "not in docs/messages.md:\n" + "\n".join(unknown[:40])


def test_every_catalogued_message_is_produced_by_some_test():
    if not message_record.FULL_RUN["value"]:
        pytest.skip("only a run of the whole suite sees every message")
    entries = M.catalogue()
    missing = [f"{e.source}: {e.template}" for e in entries
               if not any(e.matches(m) for m in message_record.SEEN)]
    assert not missing, f"{len(missing)} catalogued message(s) no test produces:\n" + "\n".join(missing)
