"""pipeline.simulate output contract and robustness on awkward meshes."""
from __future__ import annotations

import numpy as np
import pytest

from tests.surface.meshes import fuel_of, grid_plane, ignition_on
from usdfire.model import MemorySink, Settings, SimInputs, StageInfo
from usdfire.solver_params import check, surface_params
from usdfire.surface.pipeline import simulate, simulate_fuel
from usdfire.fields.speed import SpeedModel
from usdfire.surface.topology import build_topology


def _inputs(fuels, ignitions, fps=2.0, end=10.0):
    st = Settings(path="/World/Fire", start_time_code=0.0, end_time_code=end, time_codes_per_second=fps,
                  spread_speed=0.05)
    stage = StageInfo(path="", default_prim="World", up_axis="Z", meters_per_unit=1.0,
                      time_codes_per_second=fps, start_time_code=0.0, end_time_code=end)
    return SimInputs(stage=stage, settings=st, fuels=fuels, ignitions=ignitions)


def test_memorysink_names_closed_curves_and_time_codes():
    P, F = grid_plane(30, 2.0)
    fuel = fuel_of(P, F, path="/World/Ground")
    ig = ignition_on(P, F, [0.1, 0.0, 0.0], target="/World/Ground", time=1.0)
    sink = MemorySink()
    inp = _inputs([fuel], [ig])
    out = simulate(inp, surface_params(inp.settings), sink)
    curves = sink.get("curves", "Fronts/World__Ground")
    assert sorted(curves) == list(np.arange(0.0, 11.0))         # one sample per frame
    for code, rec in curves.items():
        assert rec["wrap"] == "periodic"
        assert rec["counts"].sum() == len(rec["points"])
        assert np.all(rec["counts"] >= 3)
        if code < 2.0:                                          # ignites at 1 s = code 2
            assert len(rec["counts"]) == 0
    assert len(curves[10.0]["counts"]) == 1
    pv = sink.get("primvar", "/World/Ground.fire:ignitionTime")[None]["values"]
    res = out["/World/Ground"]
    fin = np.isfinite(res.arrival_time)
    assert np.allclose(pv[fin], res.arrival_time[fin] * 2.0)    # seconds -> time codes
    assert np.all(np.isinf(pv[~fin])) and np.all(pv[fin] >= 2.0 - 1e-9)
    d = np.linalg.norm(P[:, :2] - [0.1, 0.0], axis=1)
    assert np.all(fin[d < 0.05 * 4.0 - 0.1]) and not np.any(fin[d > 0.05 * 4.0 + 0.1])


def test_bad_primvar_and_seed_raise_naming_prim_and_attribute():
    P, F = grid_plane(5, 1.0)
    fuel = fuel_of(P, F, density=-np.ones(len(P)))
    with pytest.raises(ValueError, match=r"/World/Fuel.*primvars:fire:fuelDensity.*-1"):
        check(SimInputs(stage=StageInfo(path="", default_prim="World", up_axis="Z", meters_per_unit=1.0,
                                        time_codes_per_second=24.0, start_time_code=1.0, end_time_code=3.0),
                        settings=Settings(path="/World/Fire", start_time_code=1.0, end_time_code=3.0,
                                          time_codes_per_second=24.0), fuels=[fuel]))
    ig = ignition_on(P, F, [0, 0, 0])
    ig.faces = np.array([10 ** 6])
    with pytest.raises(ValueError, match=r"/World/Ignite.*fire:points"):
        simulate_fuel(fuel_of(P, F), [ig], SpeedModel(base=0.05), np.arange(3.0))


def _awkward_mesh():
    """Grid with a square hole, a non-manifold fin, a degenerate face and a far island."""
    P, F = grid_plane(30, 2.0)
    cen = P[F].mean(axis=1)
    hole = (np.abs(cen[:, 0] - 0.4) < 0.2) & (np.abs(cen[:, 1]) < 0.2)
    F = F[~hole]
    # fin: a vertical triangle on an interior edge -> that edge has 3 faces
    i0 = int(np.argmin(np.linalg.norm(P[:, :2] - [-0.4, 0.0], axis=1)))
    nb = F[np.any(F == i0, axis=1)][0]
    j0 = [v for v in nb if v != i0][0]
    top = len(P)
    P = np.vstack([P, (P[i0] + P[j0]) / 2 + [0, 0, 0.1]])
    F = np.vstack([F, [i0, j0, top]])
    # degenerate: a zero-area face on an existing edge (third vertex at its midpoint)
    k0 = int(np.argmin(np.linalg.norm(P[:, :2] - [-0.6, 0.5], axis=1)))
    nb2 = F[np.any(F == k0, axis=1)][0]
    l0 = [v for v in nb2 if v != k0][0]
    mid = len(P)
    P = np.vstack([P, (P[k0] + P[l0]) / 2])
    F = np.vstack([F, [k0, l0, mid]])
    # island: a separate small patch far away
    Pi, Fi = grid_plane(4, 0.3)
    Fi = Fi + len(P)
    P = np.vstack([P, Pi + [3.0, 0, 0]])
    F = np.vstack([F, Fi])
    return P, F, len(P) - len(Pi)


def test_holes_borders_nonmanifold_degenerate_do_not_crash():
    P, F, island0 = _awkward_mesh()
    topo = build_topology(P, F)
    assert topo.nonmanifold.sum() >= 1 and topo.degenerate.sum() >= 1
    assert np.any(topo.adj < 0)
    s = 0.05
    res = simulate_fuel(fuel_of(P, F), [ignition_on(P, F, [-0.2, 0.0, 0.0])],
                        SpeedModel(base=s), np.arange(0.0, 60.0, 5.0))
    a = res.arrival_time
    assert not np.any(a < 0)
    assert np.all(~np.isfinite(a[island0:]))                 # disconnected: never reached
    main = np.arange(island0)
    used = np.zeros(len(P), dtype=bool)
    used[F.ravel()] = True                                   # hole-interior vertices are orphans
    flat = (np.abs(P[main, 2]) < 1e-12) & used[main]
    assert np.mean(np.isfinite(a[main][flat])) > 0.99        # everything else burnt
    for fr in res.fronts:
        assert fr.counts.sum() == len(fr.points) and np.all(np.isfinite(fr.points))
    # behind the hole the front arrives later than straight-line distance allows
    far = int(np.argmin(np.linalg.norm(P[main, :2] - [0.75, 0.0], axis=1)))
    assert a[far] > np.linalg.norm(P[far, :2] - [-0.2, 0.0]) / s + 1.0


def test_burnt_ground_is_never_reentered():
    P, F = grid_plane(40, 2.0, jitter=0.2)
    s = 0.05
    res = simulate_fuel(fuel_of(P, F), [ignition_on(P, F, [[-0.3, 0, 0], [0.3, 0.1, 0]])],
                        SpeedModel(base=s), np.arange(0.0, 20.0, 1.0))
    from scipy.spatial import cKDTree
    tree = cKDTree(P)
    h = 2.0 / 40
    for fr in res.fronts:
        if not len(fr.counts):
            continue
        # every front point is where the fire is now: nearby vertices ignite within
        # a face's travel of this frame, none burnt long before
        interior = np.max(np.abs(fr.points[:, :2]), axis=1) < 1 - 1e-9   # border part stays
        _, nn = tree.query(fr.points[interior], k=1)
        a = res.arrival_time[nn]
        assert np.all(~np.isfinite(a) | (a > fr.seconds - 1.5 * h / s)), fr.seconds
