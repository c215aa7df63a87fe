"""Flame particles read back from a stage's ``Particles`` Points glow by ``fire:look:intensity``."""
from __future__ import annotations

import numpy as np
import pytest

import usdfire  # noqa: F401  (registers the schema before any stage is opened)
from pxr import Sdf, UsdGeom

from usd_helpers import new_stage
from usdfire import tokens as T


def _stage_with_particles(intensity: float | None):
    stage = new_stage()
    sim = stage.DefinePrim("/World/Fire", T.FIRE_SIMULATION)
    if intensity is not None:
        sim.CreateAttribute("fire:look:intensity", Sdf.ValueTypeNames.Float).Set(intensity)
    pts = UsdGeom.Points.Define(stage, sim.GetPath().AppendChild(T.OUT_PARTICLES))
    rng = np.random.default_rng(0)
    p = rng.uniform(-0.2, 0.2, (40, 3))
    pts.GetPointsAttr().Set(p.tolist(), 1.0)
    pts.GetWidthsAttr().Set([0.05] * 40, 1.0)
    UsdGeom.PrimvarsAPI(pts).CreatePrimvar("fire:temperature", Sdf.ValueTypeNames.FloatArray).Set(
        [1400.0] * 40, 1.0)
    return stage


@pytest.mark.parametrize("intensity, lit", [(None, True), (2.0, True), (0.0, False)])
def test_particle_glow_follows_the_look_intensity(intensity, lit):
    from usdfire.render_stage import voxel_volumes
    vols = voxel_volumes(_stage_with_particles(intensity), 1.0)
    assert len(vols) == 1
    total = float(vols[0].emission.sum())
    if lit:
        assert total > 0.0
    else:
        assert total == 0.0


def test_particle_glow_scales_linearly_with_intensity():
    from usdfire.render_stage import voxel_volumes
    e1 = voxel_volumes(_stage_with_particles(1.0), 1.0)[0].emission
    e2 = voxel_volumes(_stage_with_particles(2.0), 1.0)[0].emission
    np.testing.assert_allclose(e2, 2.0 * e1, rtol=1e-5, atol=1e-7)
