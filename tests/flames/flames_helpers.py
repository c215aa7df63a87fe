"""Shared builders for the flames tests: meshes, stages, surface results."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from usdfire.model import FuelMesh, Ignition, Settings, SimInputs, StageInfo, WindBasis


@dataclass
class SurfaceResultStub:
    """What usdfire.surface.pipeline.simulate returns per fuel (the fields flames read)."""

    fuel: FuelMesh
    arrival_time: np.ndarray


def fuel_from(mesh: trimesh.Trimesh, path="/World/Fuel", burn=4.0, density=None,
              combustible=True) -> FuelMesh:
    v = np.asarray(mesh.vertices, dtype=np.float64)
    d = np.ones(len(v)) if density is None else np.asarray(density, dtype=np.float64)
    return FuelMesh(path=path, name=path.rsplit("/", 1)[-1], points=v, faces=np.asarray(mesh.faces, np.int64),
                    density=d,
                    oxygen=np.ones(len(v)), burn_duration=burn, combustible=combustible)


def plane_mesh(size=1.0, n=20, up="Z") -> trimesh.Trimesh:
    """Flat square [0,size]^2 triangulated n x n, normal along the up axis."""
    xs = np.linspace(0.0, size, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    if up == "Y":
        pts = pts[:, [0, 2, 1]]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return trimesh.Trimesh(pts, faces, process=False)


def stage(up="Z", start=0.0, end=24.0, fps=24.0) -> StageInfo:
    return StageInfo(path="", default_prim="World", up_axis=up, meters_per_unit=1.0,
                     time_codes_per_second=fps, start_time_code=start, end_time_code=end)


def settings(start=0.0, end=24.0, fps=24.0, **kw) -> Settings:
    return Settings(path="/World/Fire", start_time_code=start, end_time_code=end, time_codes_per_second=fps, **kw)


def wind(kind="uniform", direction=(1.0, 0.0, 0.0), speed=1.0, origin=(0.0, 0.0, 0.0),
         radius=0.0, frequency=1.0, seed=0, path="/World/Wind", **kw) -> WindBasis:
    d = np.asarray(direction, dtype=np.float64)
    return WindBasis(path=path, type=kind, origin=np.asarray(origin, dtype=np.float64),
                     direction=d / np.linalg.norm(d), speed_times=np.zeros(1),
                     speed_values=np.array([float(speed)]), radius=radius, frequency=frequency, seed=seed, **kw)


def inputs(fuels, winds=(), ignitions=(), up="Z", **kw) -> SimInputs:
    s = settings(**kw)
    st = stage(up, s.start_time_code, s.end_time_code, s.time_codes_per_second)
    return SimInputs(stage=st, settings=s, fuels=list(fuels), volumes=[], ignitions=list(ignitions), winds=list(winds))


def ignition(fuel: FuelMesh, point, time=0.0, path="/World/Ignite") -> Ignition:
    mesh = trimesh.Trimesh(fuel.points, fuel.faces, process=False)
    p = np.asarray(point, dtype=np.float64).reshape(-1, 3)
    sp, _, f = trimesh.proximity.closest_point(mesh, p)
    return Ignition(path=path, target=fuel.path, points=p, surface_points=sp, faces=np.asarray(f, np.int64), time=time)
