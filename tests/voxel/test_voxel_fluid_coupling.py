"""Voxel fire -> smoke/heat solver: per-frame particle records, their emitters, and the chained run."""
from dataclasses import replace

import numpy as np
import pytest

from usdfire.model import MemorySink
from usdfire.sim import run
from usdfire.sources import fire_emitters
from usdfire.solver_params import fluid_params, voxel_params
from usdfire.voxel.pipeline import simulate

from voxel_helpers import box_density, inputs, volume

H = 0.02                      # input voxel size
H_SIM = 0.025                 # voxel-fire grid: deliberately not the input's, V_p must follow it
BOX_LO, BOX_HI = np.array([0.06, 0.06, 0.04]), np.array([0.24, 0.24, 0.16])


def _wood_inputs(frames=10):
    wood = box_density((16, 16, 12), H, BOX_LO, BOX_HI)
    vol = volume("Wood", wood, H, burn=1.0)
    return inputs([vol], seeds=[[0.15, 0.15, 0.17]], frames=frames, speed=0.4)


@pytest.fixture(scope="module")
def burnt():
    inp = _wood_inputs()
    sink = MemorySink()
    res = simulate(inp, voxel_params(inp.settings, padding=3, voxel_size=H_SIM), sink)
    return inp, sink, res


def test_particle_frames_follow_the_written_frames(burnt):
    inp, sink, res = burnt
    clock = inp.clock
    frames = res.particle_frames
    assert len(frames) == len(clock.codes)
    np.testing.assert_array_equal([f.seconds for f in frames], clock.seconds)
    np.testing.assert_array_equal([f.time_code for f in frames], clock.codes)
    assert [len(f) for f in frames] == res.particle_counts
    assert len(frames[0]) == 0                         # nothing has burnt at the first frame
    assert len(frames[-1]) > 100                       # and the box is burning by the last
    written = sink.get("points", "Particles")
    dom = res.domain
    lo, hi = dom.origin, dom.origin + (np.array(dom.shape) - 1) * dom.h
    for f in frames:
        out = written[f.time_code]
        assert f.positions.shape == (len(f), 3) and f.velocities.shape == (len(f), 3)
        assert f.positions.dtype == np.float32 and not f.positions.flags.writeable
        np.testing.assert_allclose(f.positions, out["points"], rtol=0, atol=1e-6)
        np.testing.assert_allclose(f.temperatures, out["primvars"]["fire:temperature"], rtol=1e-6)
        assert not np.shares_memory(f.positions, out["points"])
        if len(f):
            assert np.all(f.positions >= lo - 1e-6) and np.all(f.positions <= hi + 1e-6)
            assert np.all(f.temperatures > f.ambient_temperature)
            assert np.all(f.temperatures <= f.flame_temperature + 1e-3)
    # the particles rise out of the top of the burning box, not through its floor
    assert np.median(frames[-1].positions[:, 2]) > BOX_LO[2]


def test_fire_emitters_use_the_voxel_particles(burnt):
    inp, _, res = burnt
    s = inp.settings
    secs = inp.clock.seconds
    em = fire_emitters(inp, {}, None, res)
    # before any particle exists: no emitters at all
    for t in (secs[0] - 1.0, secs[0], 0.5 * (secs[0] + secs[1])):
        pos, heat, smoke, vel = em(t)
        assert pos.shape == (0, 3) and heat.size == 0 and smoke.size == 0
    # between frames k and k+1 the particles of frame k emit
    k = len(secs) - 3
    f = res.particle_frames[k]
    assert len(f) > 50
    pos, heat, smoke, vel = em(secs[k] + 0.5 / inp.clock.fps)
    np.testing.assert_allclose(pos, f.positions, atol=1e-6)
    np.testing.assert_allclose(vel, f.velocities, atol=1e-6)
    assert res.domain.h == pytest.approx(H_SIM)
    w = (f.temperatures.astype(float) - s.fluid_ambient_temperature) / (
        f.flame_temperature - s.fluid_ambient_temperature)
    assert np.all(heat > 0) and np.all(smoke > 0)
    np.testing.assert_allclose(heat, s.fluid_heat_rate * H_SIM ** 3 * w, rtol=1e-5)
    np.testing.assert_allclose(smoke, s.fluid_smoke_rate * H_SIM ** 3 * w, rtol=1e-5)
    # a hotter ambient: particles no hotter than the air give nothing, the rest less
    warm = replace(inp, settings=replace(s, fluid_ambient_temperature=1000.0))
    _, heat_w, _, _ = fire_emitters(warm, {}, None, res)(secs[k] + 0.5 / inp.clock.fps)
    cold = f.temperatures <= 1000.0
    assert cold.any() and (~cold).any()
    assert np.all(heat_w[cold] == 0) and np.all(heat_w[~cold] > 0)
    assert np.all(heat_w[~cold] < heat[~cold])


def test_voxel_fire_heats_the_fluid_over_the_volume():
    inp = _wood_inputs()
    inp.settings.fluid_enabled = True
    inp.settings.fluid_resolution = (12, 12, 12)
    inp.settings.fluid_ambient_temperature = 300.0
    assert fluid_params(inp).physics.ambient == 300.0
    sink = MemorySink()
    run(inp, sink, progress=False)                  # voxel fire, then the fluid it drives
    smoke = sink.get("volume", "Smoke")
    codes = sorted(smoke)
    assert codes == list(inp.clock.codes)
    first = smoke[codes[0]]["grids"]["temperature"]
    np.testing.assert_allclose(first.data, 300.0, atol=1e-3)   # the air starts at fire:fluid:ambient
    last = smoke[codes[-1]]["grids"]["temperature"]
    T, hf = last.data, last.voxel_size
    assert T.min() >= 300.0 - 1e-2
    assert T.max() > 300.0 + 50.0                   # the burning box heated the gas
    centres = last.origin + np.indices(T.shape).transpose(1, 2, 3, 0) * hf
    hottest = centres[np.unravel_index(T.argmax(), T.shape)]
    assert np.all(hottest >= BOX_LO - hf) and np.all(hottest <= BOX_HI + hf)
    excess = np.clip(T - 300.0, 0, None)
    centroid = (centres * excess[..., None]).sum((0, 1, 2)) / excess.sum()
    assert np.all(centroid[:2] >= BOX_LO[:2] - hf) and np.all(centroid[:2] <= BOX_HI[:2] + hf)
    assert centroid[2] >= BOX_LO[2] - hf
    # far from the fire the gas stays at ambient
    far = np.linalg.norm(centres - 0.5 * (BOX_LO + BOX_HI), axis=-1) > 4 * hf
    assert far.any() and np.all(T[far] < 300.0 + 5.0)
