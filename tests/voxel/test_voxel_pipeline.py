"""Whole voxel-fire pipeline: outputs, monotone consumption, inert parts, wind-driven spread."""
import numpy as np
import pytest

from usdfire.model import MemorySink, WindBasis
from usdfire.solver_params import voxel_params
from usdfire.voxel.pipeline import simulate

from voxel_helpers import box_density, inputs, volume

H = 0.02


def _wood_and_metal():
    n = (20, 20, 12)
    wood = box_density(n, H, (0.04, 0.04, 0.04), (0.34, 0.34, 0.18))
    metal = box_density(n, H, (0.12, 0.12, 0.08), (0.26, 0.26, 0.12))
    wood = np.where(metal > 0, 0.0, wood).astype(np.float32)     # metal core, no wood in it
    return volume("Wood", wood, H, burn=0.25), volume("Metal", metal, H, combustible=False)


def test_material_only_decreases_and_metal_never_changes():
    wood, metal = _wood_and_metal()
    inp = inputs([wood, metal], seeds=[[0.19, 0.19, 0.3]], target=wood.path, frames=20, speed=0.4)
    sink = MemorySink()
    res = simulate(inp, voxel_params(inp.settings, padding=3), sink)
    w = sink.get("volume", "Burn/World__Wood")
    m = sink.get("volume", "Burn/World__Metal")
    codes = sorted(w)
    assert codes == list(inp.clock.codes) and sorted(m) == codes
    frames = [w[c]["grids"]["density"].data for c in codes]
    for a, b in zip(frames, frames[1:]):
        assert np.all(b <= a)                                   # exact: np.minimum in consume
    assert frames[-1].sum() < 0.9 * frames[0].sum()            # it did burn
    metal0 = m[codes[0]]["grids"]["density"].data
    for c in codes:
        np.testing.assert_array_equal(m[c]["grids"]["density"].data, metal0)
    assert not np.any(np.isfinite(res.ignition_time[res.domain.owner < 0] if False else
                                  res.ignition_time[(res.domain.inert >= 0.5) & (res.domain.owner < 0)]))
    # the wood over the metal's top burnt through: metal surface voxels now see air
    top = (res.domain.inert >= 0.5)
    above = np.roll(top, 1, axis=2) & ~top
    assert np.mean(res.material[above] < 0.5) > 0.5
    # outputs: particles with age/temperature, front points on the wood
    p = sink.get("points", "Particles")
    last = p[codes[len(codes) // 2]]
    assert last["points"].shape[0] > 0
    T = last["primvars"]["fire:temperature"]
    age = last["primvars"]["fire:age"]
    assert np.all(T <= 1400.0 + 1e-9) and np.all(T > 293.0)
    assert np.corrcoef(age, T)[0, 1] < -0.5                     # cooling with age
    assert ("points", "FrontPoints/World__Wood") in sink.records
    assert ("points", "FrontPoints/World__Metal") not in sink.records
    assert np.isfinite(res.max_wind)


def _plate_spread(wind, extra_winds=()):
    n = (8, 14, 44)
    plate = box_density(n, H, (0.06, 0.04, 0.04), (0.1, 0.22, 0.82))
    vol = volume("Plate", plate, H, burn=5.0)
    inp = inputs([vol], seeds=[[0.12, 0.13, 0.43]], frames=18, speed=0.3, wind=wind, slope=0.0)
    inp.winds.extend(extra_winds)
    res = simulate(inp, voxel_params(inp.settings, padding=3, buoyancy=0.0), MemorySink())
    ign = np.argwhere(np.isfinite(res.ignition_time))
    z = res.domain.to_world(ign)[:, 2]
    return z.max() - 0.43, 0.43 - z.min()


def test_upward_wind_keeps_fire_from_spreading_down():
    # slopeFactor 0 and no buoyancy: without wind the spread is symmetric in z;
    # a 2 m/s updraft speeds the upward front by ~e^{k_w w/U} and slows the
    # downward one by its inverse (surface speed model), as in the paper's table.
    up0, down0 = _plate_spread(None)
    assert 0.6 < down0 / up0 < 1.6
    up1, down1 = _plate_spread([0.0, 0.0, 2.0])
    # measured: up 0.37 m / down 0.15 m with the updraft. The downward front is
    # slowed by e^-2 but the seed ring, gap-filling respawns and the slower
    # near-wall wind of the LBM boundary layer leave some creep: down < up/2.
    print("no wind up/down", up0, down0, "updraft up/down", up1, down1)
    assert down1 < 0.5 * up1
    assert up1 > 1.3 * up0 and down1 < 0.8 * down0


def test_local_wind_bases_reach_the_voxel_fire():
    # A radial FireWind from a point far below the plate blows (almost) straight
    # up along it. The lattice's faces can only carry a free stream, so this
    # basis is superposed on the LBM wind: the front must feel it like the
    # uniform updraft above (before, non-uniform bases were ignored: symmetric).
    radial = WindBasis(path="/World/Radial", type="radial", origin=np.array([0.08, 0.13, -1.0]),
                       direction=np.array([0.0, 0.0, 1.0]), speed_times=np.array([0.0]),
                       speed_values=np.array([2.0]), radius=0.0, frequency=1.0)
    up, down = _plate_spread(None, [radial])
    assert down < 0.5 * up
