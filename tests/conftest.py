"""Shared fixtures: small stages built with the authoring API; every finding the suite sees
is recorded for the message catalogue's test (``tests/test_messages.py``, run last)."""
from __future__ import annotations

from pathlib import Path

import pytest

import usdfire  # noqa: F401  (registers the schema before any stage is opened)
from usdfire.stage.author import add_ignition, add_simulation, apply_fuel
from usd_helpers import make_grid_mesh, new_stage


@pytest.fixture
def fire_stage(tmp_path):
    """A saved stage: a 4×4 grid fuel, one ignition, a simulation; returns its path."""
    path = tmp_path / "scene.usda"
    stage = new_stage(path)
    mesh = make_grid_mesh(stage, "/World/Plane")
    apply_fuel(mesh.GetPrim(), density=1.0)
    add_ignition(stage, "/World/Fire/Ignite", target="/World/Plane", points=[(0.5, 0.1, 0.5)])
    add_simulation(stage, "/World/Fire", spread_speed=0.1, end_time=5)
    stage.GetRootLayer().Save()
    return path


# -- the message catalogue's record --------------------------------------------------
from usdfire.stage.problems import Problem  # noqa: E402

#: the message of every Problem constructed while the suite runs (this process)
SEEN_MESSAGES: set[str] = set()
_problem_init = Problem.__init__


def _recording_init(self, *args, **kwargs):
    _problem_init(self, *args, **kwargs)
    SEEN_MESSAGES.add(self.message)


Problem.__init__ = _recording_init
CATALOGUE_TEST = "test_messages.py"
#: whether this session collected every test module of the suite (then the catalogue's
#: "every message is produced by some test" is checked too)
FULL_RUN = {"value": False}


def pytest_collection_modifyitems(session, config, items):
    """The catalogue's test runs after every other test; note whether the run is whole."""
    items.sort(key=lambda it: Path(str(it.fspath)).name == CATALOGUE_TEST)
    tests = Path(__file__).parent
    every = {p for p in tests.rglob("test_*.py") if "__pycache__" not in p.parts}
    collected = {Path(str(it.fspath)) for it in items}
    FULL_RUN["value"] = not config.option.keyword and every <= collected
