"""Per-fuel output names (usdfire.stage.naming): stable, unique, valid, linked back."""
from __future__ import annotations

import pytest
from pxr import Sdf, Usd

from usdfire.stage.naming import (burn_path, fronts_path, link_source, output_name, output_sources,
                                  source_of)


def test_names_join_the_full_path():
    assert output_name("/Set/King/Geom/Render") == "Set__King__Geom__Render"
    assert output_name("/Set/Queen/Geom/Render") == "Set__Queen__Geom__Render"
    assert fronts_path("/World/Ball") == "Fronts/World__Ball"
    assert burn_path("/World/Ball") == "Burn/World__Ball"


@pytest.mark.parametrize("a, b", [("/A_/B", "/A/_B"), ("/A__B/C", "/A/B__C"), ("/x/y__", "/x__/y")])
def test_ambiguous_joins_get_distinct_hashed_names(a, b):
    na, nb = output_name(a), output_name(b)
    assert na != nb
    assert "_h" in na and "_h" in nb
    assert output_name(a) == na                       # stable: a function of the path alone


def test_names_are_valid_prim_names_and_unique_over_many_paths():
    paths = [f"/Set/{p}/Geom/Render" for p in ("King", "Queen", "King_1", "King__1", "_King", "Kïng")]
    names = [output_name(p) for p in paths]
    assert len(set(names)) == len(names)
    assert all(Sdf.Path.IsValidIdentifier(n) for n in names if n.isascii())
    stage = Usd.Stage.CreateInMemory()
    for n in names:                                    # each can be defined as a prim
        assert stage.DefinePrim(f"/Fire/Fronts/{n}")
    assert set(output_sources(paths).values()) == set(paths)


def test_empty_path_uses_the_fallback_name_and_bad_paths_are_refused():
    assert output_name("", "Wood") == "Wood"
    with pytest.raises(ValueError):
        output_name("")
    with pytest.raises(ValueError, match="not an absolute prim path"):
        output_name("World/Ball")


def test_source_relationship_round_trip():
    stage = Usd.Stage.CreateInMemory()
    fuel = stage.DefinePrim("/Set/King/Geom/Render", "Mesh")
    out = stage.DefinePrim(f"/Set/Fire/{fronts_path(str(fuel.GetPath()))}", "BasisCurves")
    link_source(out, str(fuel.GetPath()))
    assert source_of(out) == fuel
    assert source_of(stage.DefinePrim("/Other")) is None
