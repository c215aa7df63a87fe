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


# -- the message catalogue's record (tests/message_record.py) ------------------------
import message_record  # noqa: E402

message_record.install()


def pytest_collection_modifyitems(session, config, items):
    """The catalogue's test runs after every other test; note whether the run is whole."""
    message_record.order_and_note(config, items, Path(__file__).parent)
