"""Shared builders for the voxel tests (plain model objects, no USD)."""
import numpy as np

from usdfire.model import (FuelVolume, Ignition, Settings, SimInputs, StageInfo, WindBasis)


def box_density(n, h, lo, hi, ramp=3.0):
    """Smooth box density over n voxels of size h (origin at voxel 0 = 0): 0.5 on the box faces."""
    idx = np.indices(n).astype(float) * h
    d = np.full(n, np.inf)
    for a in range(3):
        d = np.minimum(d, np.minimum(idx[a] - lo[a], hi[a] - idx[a]))
    return np.clip(0.5 + d / (ramp * h), 0, 1).astype(np.float32)


def volume(name, density, h, origin=(0, 0, 0), combustible=True, burn=2.0, fuel=1.0):
    m = np.eye(4)
    m[:3, :3] *= h
    m[:3, 3] = origin
    return FuelVolume(path=f"/World/{name}", name=name, density=density, index_to_world=m,
                      isovalue=0.5, burn_duration=burn, fuel_density=fuel, oxygen=1.0,
                      combustible=combustible)


def inputs(volumes, seeds=None, target=None, frames=24, fps=24.0, speed=0.2, wind=None,
           slope=1.0, seed=0):
    st = StageInfo(path="", default_prim="World", up_axis="Z", meters_per_unit=1.0,
                   time_codes_per_second=fps, start_time_code=1, end_time_code=frames)
    se = Settings(path="/World/Fire", start_time_code=1, end_time_code=frames,
                  time_codes_per_second=fps, seed=seed, spread_speed=speed,
                  spread_slope_factor=slope)
    igs = []
    if seeds is not None:
        seeds = np.asarray(seeds, float)
        igs.append(Ignition(path="/World/Ign", target=target or volumes[0].path, points=seeds,
                            surface_points=seeds, faces=np.full(len(seeds), -1),
                            time=1.0 / fps))
    winds = []
    if wind is not None:
        wind = np.asarray(wind, float)
        sp = float(np.linalg.norm(wind))
        winds.append(WindBasis(path="/World/Wind", type="uniform", origin=np.zeros(3),
                               direction=wind / sp, speed_times=np.array([0.0]),
                               speed_values=np.array([sp]), radius=0.0, frequency=1.0))
    return SimInputs(stage=st, settings=se, volumes=list(volumes), ignitions=igs, winds=winds)
