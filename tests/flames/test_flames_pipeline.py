"""flames.pipeline.simulate end to end on a MemorySink."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from flames_helpers import SurfaceResultStub, fuel_from, ignition, inputs, plane_mesh, wind
from usdfire.flames.lifecycle import VARIATION
from usdfire.flames.pipeline import simulate
from usdfire.flames.planting import barycentric_of, interpolate, is_burning
from usdfire.model import MemorySink
from usdfire.solver_params import flames_params


def run_flames(inp, surface_results, sink):
    """The flames solver on ``inp`` with the params its settings give."""
    return simulate(inp, flames_params(inp.settings), sink, surface_results)


def _sphere_run(seed=0, detach=0.5, winds=None, end=36.0):
    fuel = fuel_from(trimesh.creation.icosphere(3, radius=0.5), "/World/Sphere", burn=1.0)
    top = np.array([0.0, 0.0, 0.5])
    speed = 0.25
    geo = 0.5 * np.arccos(np.clip(fuel.points @ top / 0.25, -1, 1))
    arrival = geo / speed                       # exact geodesic circle front from the pole
    ig = ignition(fuel, top)
    inp = inputs([fuel], winds=winds or [wind("uniform", (1, 0, 0), speed=0.6)], ignitions=[ig],
                 up="Z", end=end, seed=seed, spread_speed=speed, flames_density=300.0,
                 flames_lifetime=0.5, flames_detach_rate=detach)
    sink = MemorySink()
    res = run_flames(inp, {fuel.path: SurfaceResultStub(fuel, arrival)}, sink)
    return fuel, arrival, inp, sink, res


def test_attached_roots_on_surface_in_burning_region_and_lengths_bounded():
    fuel, arrival, inp, sink, res = _sphere_run()
    s = inp.settings
    mesh = trimesh.Trimesh(fuel.points, fuel.faces, process=False)
    n_live = 0
    for fr in res.frames:
        att = ~fr.detached
        roots = fr.points[att, 0]
        if len(roots) == 0:
            continue
        n_live += len(roots)
        _, dist, face = trimesh.proximity.closest_point(mesh, roots)
        assert np.max(dist) < 1e-9
        a = interpolate(arrival, fuel, face, barycentric_of(fuel, face, roots))
        assert np.all(is_burning(a, fr.seconds, fuel.burn_duration))
        # attached: exactly the paper's clamped quadratic of each flame's own T
        # (T varied +-20%, cut to the root's remaining burn time), 0 at birth and
        # death, its peak at mid-life
        T, pk, age = fr.lifetimes[att], fr.peaks[att], fr.ages[att]
        assert np.allclose(fr.lengths[att], pk * np.maximum(0, 1 - (2 * age / T - 1) ** 2), atol=1e-15)
        assert np.all(fr.plateaus == 0)
        assert np.all((pk >= (1 - VARIATION) * s.flames_peak_length - 1e-12)
                      & (pk <= (1 + VARIATION) * s.flames_peak_length + 1e-12))
        assert np.all(T <= (1 + VARIATION) * s.flames_lifetime + 1e-12)
        assert np.all(age < T)
        # the flame dies (length 0) no later than its root burns out
        assert np.all(fr.seconds - age + T <= a + fuel.burn_duration + 1e-9)
        seg = np.linalg.norm(np.diff(fr.points, axis=1), axis=2)
        assert np.allclose(seg.sum(axis=1), fr.lengths, atol=1e-12)
    assert n_live > 200


def test_detached_flames_move_with_the_wind_shrink_and_die():
    w = 0.6
    fuel, arrival, inp, sink, res = _sphere_run(detach=3.0)
    b = res.buoyancy
    vel = np.array([w, 0.0, b])                  # uniform wind + buoyancy: Euler is exact
    dt = 1.0 / inp.clock.fps
    seen = 0
    for f0, f1 in zip(res.frames[:-1], res.frames[1:]):
        i0 = {k: j for j, k in enumerate(f0.ids)}
        for j, k in enumerate(f1.ids):
            if f1.detached[j] and k in i0 and f0.detached[i0[k]]:
                seen += 1
                assert np.allclose(f1.points[j, 0] - f0.points[i0[k], 0], dt * vel, atol=1e-12)
                assert f1.lengths[j] <= f0.lengths[i0[k]] + 1e-15
    assert seen > 20
    # gone by end of life: no flame is ever older than the longest lifetime
    assert max(fr.ages.max() for fr in res.frames if len(fr.ages)) < (1 + VARIATION) * 0.5


def test_steady_burning_plane_carries_density_times_area_flames():
    # Little's law: births at density/T per area per second, mean life T, so a
    # steadily burning area A holds Poisson(density*A) live flames (M/G/inf).
    # 4.5 sigma bound on a single frame.
    mesh = plane_mesh(1.0, 10)
    fuel = fuel_from(mesh, burn=100.0)
    arrival = np.full(fuel.vertex_count, -50.0)
    inp = inputs([fuel], up="Z", end=3.0, flames_density=400.0, flames_lifetime=0.4,
                 spread_speed=0.1)
    res = run_flames(inp, {fuel.path: SurfaceResultStub(fuel, arrival)}, MemorySink())
    for fr in res.frames:
        assert abs(len(fr.ids) - 400.0) <= 4.5 * np.sqrt(400.0)


def test_still_air_flames_rise_against_gravity():
    fuel = fuel_from(plane_mesh(1.0, 8, up="Y"), burn=100.0)
    inp = inputs([fuel], up="Y", end=4.0, flames_density=100.0, spread_speed=0.1)
    res = run_flames(inp, {fuel.path: SurfaceResultStub(fuel, np.full(fuel.vertex_count, -5.0))},
                     MemorySink())
    fr = res.frames[-1]
    assert len(fr.ids) > 50
    d = fr.points[:, -1] - fr.points[:, 0]
    assert np.allclose(d, fr.lengths[:, None] * [0.0, 1.0, 0.0], atol=1e-12)


def test_records_are_written_per_frame_and_reproducible():
    _, _, inp, sink, res = _sphere_run(seed=3)
    rec = sink.get("curves", "Flames")
    assert sorted(rec) == list(inp.clock.codes)
    first = rec[inp.clock.codes[0]]
    assert first["counts"].size == 0            # t = 0: the front has not left the pole yet
    last = rec[inp.clock.codes[-1]]
    n = inp.settings.flames_segments
    assert last["wrap"] == "nonperiodic" and np.all(last["counts"] == n + 1)
    assert last["widths"].shape == (last["points"].shape[0],)
    assert set(last["uniform_primvars"]) >= {"fire:age", "fire:detached"}
    assert last["uniform_primvars"]["fire:detached"].dtype == bool
    _, _, _, sink2, _ = _sphere_run(seed=3)
    for code, p in rec.items():
        q = sink2.get("curves", "Flames")[code]
        assert np.array_equal(p["points"], q["points"]) and np.array_equal(p["widths"], q["widths"])
        for k in p["uniform_primvars"]:
            assert np.array_equal(p["uniform_primvars"][k], q["uniform_primvars"][k])
    _, _, _, sink3, _ = _sphere_run(seed=4)
    other = sink3.get("curves", "Flames")[inp.clock.codes[-1]]["points"]
    assert other.shape != last["points"].shape or not np.array_equal(other, last["points"])


def test_candle_is_one_steady_flame_on_the_ignition_point():
    fuel = fuel_from(trimesh.creation.icosphere(2, radius=0.02), "/World/Wick", burn=100.0)
    ig = ignition(fuel, [0.0, 0.0, 0.05], time=0.25)
    inp = inputs([fuel], winds=[wind("turbulence", speed=0.2, frequency=20.0, seed=1)], ignitions=[ig],
                 up="Z", end=48.0, spread_speed=0.0, flames_lifetime=0.5, flames_peak_length=0.05)
    sink = MemorySink()
    res = run_flames(inp, None, sink)
    for fr in res.frames:
        if fr.seconds < 0.25:
            assert len(fr.ids) == 0
            continue
        assert len(fr.ids) == 1 and not fr.detached[0] and fr.ids[0] == 0
        assert np.allclose(fr.points[0, 0], ig.surface_points[0], atol=1e-12)
        if fr.seconds >= 0.25 + 0.25:        # past the growing half-lifetime: steady peak
            assert fr.lengths[0] == pytest.approx(0.05, rel=1e-12)
    tips = np.array([fr.points[0, -1] for fr in res.frames if fr.seconds > 0.6])
    assert np.all(tips[:, 2] > 0.05)                       # buoyancy dominates the gentle turbulence
    assert np.ptp(tips[:, 0]) > 1e-4                       # and the turbulence makes it flicker


def test_disabled_and_bad_settings():
    fuel = fuel_from(plane_mesh(1.0, 2))
    sink = MemorySink()
    res = run_flames(inputs([fuel], flames_enabled=False), None, sink)
    assert res.frames == [] and sink.records == {}
    with pytest.raises(ValueError, match="/World/Fire: fire:flames:segments = 0"):
        run_flames(inputs([fuel], flames_segments=0), None, sink)
    bad = ignition(fuel, [0.5, 0.5, 0.0])
    bad.target = "/World/Nope"
    with pytest.raises(ValueError, match="/World/Ignite: fire:target = '/World/Nope'"):
        run_flames(inputs([fuel], ignitions=[bad]), None, sink)
