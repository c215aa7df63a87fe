"""Fixtures of the flames tests (helpers live in flames_helpers.py)."""
from __future__ import annotations

import pytest
import trimesh

from flames_helpers import fuel_from


@pytest.fixture
def sphere_fuel():
    return fuel_from(trimesh.creation.icosphere(4, radius=0.5), "/World/Sphere", burn=1.5)
