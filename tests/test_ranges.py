"""The range table (usdfire/ranges.py): interval semantics, agreement with the
schema docs, and the validation pass and solver guards really asking it."""
from __future__ import annotations

import math

import pytest
from pxr import Sdf, Usd

from usdfire import tokens as T
from usdfire.plugin.generate import SCHEMA_SOURCE
from usdfire.ranges import NON_NEGATIVE, POSITIVE, RANGES, Range, simulation_scalars
from usdfire.solver_params import spread_params
from usdfire.stage.problems import errors
from usdfire.stage.validate import check


def test_interval_semantics_and_words():
    seg = RANGES[T.FLAMES_SEGMENTS]
    assert [seg.contains(v) for v in (0, 1, 64, 65, 32.0)] == [False, True, True, False, True]
    assert str(seg) == "[1, 64]" and seg.rule == "in [1, 64]"
    assert NON_NEGATIVE.contains(0.0) and not NON_NEGATIVE.contains(-1e-300)
    assert not POSITIVE.contains(0.0) and POSITIVE.contains(1e-300)
    assert str(NON_NEGATIVE) == "[0, inf)" and NON_NEGATIVE.rule == ">= 0"
    assert str(POSITIVE) == "(0, inf)" and POSITIVE.rule == "> 0"
    for r in (seg, NON_NEGATIVE, POSITIVE):
        assert not any(r.contains(v) for v in (math.nan, math.inf, -math.inf, None, "x"))
    assert str(Range(2, 5, lo_open=True, hi_open=True)) == "(2, 5)"


def _schema_docs() -> dict[str, str]:
    layer = Sdf.Layer.FindOrOpen(str(SCHEMA_SOURCE))
    return {p.name: " ".join(p.documentation.split()) for prim in layer.rootPrims for p in prim.properties}


#: per-vertex primvars are documented with the attribute they override
_OVERRIDES = {T.PRIMVAR_FUEL_DENSITY: T.FUEL_DENSITY, T.PRIMVAR_OXYGEN: T.FUEL_OXYGEN}


@pytest.mark.parametrize("name", sorted(RANGES))
def test_table_agrees_with_the_schema_doc(name):
    doc = _schema_docs()[_OVERRIDES.get(name, name)]
    r = RANGES[name]
    assert str(r) in doc, f"{name}: schema doc does not state {r}: {doc!r}"
    if math.isfinite(r.cap):
        assert f"at most {r.cap:g}" in doc, f"{name}: schema doc does not state the cap {r.cap:g}"


def _outside(r: Range) -> float:
    return r.lo if r.lo_open else r.lo - 1.0


@pytest.mark.parametrize("name", simulation_scalars() + [T.FLAMES_SEGMENTS])
def test_validation_rejects_a_value_just_outside(fire_stage, name):
    stage = Usd.Stage.Open(str(fire_stage))
    attr = stage.GetPrimAtPath("/World/Fire").GetAttribute(name)
    value = _outside(RANGES[name])
    attr.Set(int(value) if name == T.FLAMES_SEGMENTS else value)
    bad = [p for p in errors(check(stage)) if p.attribute == name]
    assert bad and bad[0].path == "/World/Fire" and RANGES[name].rule.split()[-1] in bad[0].message


def test_inside_values_pass_validation(fire_stage):
    stage = Usd.Stage.Open(str(fire_stage))
    sim = stage.GetPrimAtPath("/World/Fire")
    for name in simulation_scalars():
        r = RANGES[name]
        sim.GetAttribute(name).Set(r.lo + 0.5 if r.lo_open else r.lo)
    assert not [p for p in errors(check(stage)) if p.attribute in RANGES]


def test_speed_guard_uses_the_table():
    class S:   # the few settings spread_params reads
        path, spread_speed, spread_wind_factor, spread_slope_factor = "/World/Fire", 0.1, -0.5, 1.0

    with pytest.raises(ValueError, match=r"/World/Fire: fire:spread:windFactor = -0.5 must be finite and >= 0"):
        spread_params(S())
