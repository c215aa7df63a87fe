"""Stage -> solver inputs: the one path from USD to plain dataclasses of numpy arrays.

``read(path)`` validates the stage (:mod:`usdfire.stage.validate`), then
builds :class:`usdfire.model.SimInputs`: world-space triangle meshes (polygons
fan-triangulated, transforms applied, per-vertex primvars read), ignitions
projected onto their target's surface, wind basis fields with b_i(t) from time
samples, and the simulation settings with units converted (metersPerUnit,
timeCodesPerSecond, upAxis -> gravity). Nothing past this module sees ``pxr``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, UsdVol

import usdfire  # noqa: F401  (schema registered before any stage is opened)
from usdfire import tokens as T
from usdfire.fields.triangulate import triangulate_with_source
from usdfire.model import (FuelMesh, FuelVolume, Ignition, Settings, SimInputs, StageInfo,
                           WindBasis)
from usdfire.stage.look import read_look
from usdfire.stage.problems import Problem, StageError, errors
from usdfire.stage.query import (find_simulation, open_stage, participants, relationship_targets,
                                  schema_fallback, transform_points, world_matrix)
from usdfire.stage.validate import check


def stage_info(stage: Usd.Stage) -> StageInfo:
    root = stage.GetRootLayer()
    return StageInfo(
        path=root.realPath or "",
        default_prim=stage.GetDefaultPrim().GetName() if stage.GetDefaultPrim() else "",
        up_axis=str(UsdGeom.GetStageUpAxis(stage)),
        meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
        time_codes_per_second=float(stage.GetTimeCodesPerSecond()),
        start_time_code=float(stage.GetStartTimeCode()),
        end_time_code=float(stage.GetEndTimeCode()),
    )


def _vertex_primvar(prim: Usd.Prim, name: str, n: int, fallback: float) -> np.ndarray:
    """A per-vertex fuel primvar (indices applied with ``ComputeFlattened``), or ``fallback``."""
    from usdfire.stage.typed import flattened_primvar

    attr = prim.GetAttribute(name)
    if not attr or not attr.HasAuthoredValue():
        return np.full(n, float(fallback))
    vals, interp = flattened_primvar(prim, name)
    if interp == "constant":
        return np.full(n, float(vals[0]))
    return vals


def _get(prim: Usd.Prim, name: str, time=Usd.TimeCode.Default()):
    """The typed value of a fire:* property (schema fallback when unauthored); see :mod:`.typed`."""
    from usdfire.stage.typed import expected_types, get

    if name in expected_types(prim):
        return get(prim, name, time)
    attr = prim.GetAttribute(name)
    return attr.Get(time) if attr else None


def read_mesh(prim: Usd.Prim, time: Usd.TimeCode = Usd.TimeCode.Default()) -> FuelMesh:
    """A Mesh prim with FireFuelAPI -> world-space :class:`FuelMesh` (stage units), posed
    at ``time`` (skinning included, :mod:`usdfire.stage.posed`); no motion attached."""
    from usdfire.stage.posed import posed_points

    mesh = UsdGeom.Mesh(prim)
    code = time.GetValue() if not time.IsDefault() else None
    pts = np.asarray(mesh.GetPointsAttr().Get(time), dtype=np.float64)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time))
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time))
    tris, poly = triangulate_with_source(counts, idx)
    m = world_matrix(prim, time)
    left = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    if left != (np.linalg.det(m[:3, :3]) < 0):   # keep outward normals counter-clockwise
        tris = tris[:, ::-1].copy()
    n = len(pts)
    world = transform_points(m, pts) if code is None else posed_points(prim, code)
    return FuelMesh(
        path=str(prim.GetPath()), name=prim.GetName(),
        points=world, faces=tris,
        density=_vertex_primvar(prim, T.PRIMVAR_FUEL_DENSITY, n, _get(prim, T.FUEL_DENSITY)),
        oxygen=_vertex_primvar(prim, T.PRIMVAR_OXYGEN, n, _get(prim, T.FUEL_OXYGEN)),
        burn_duration=float(_get(prim, T.FUEL_BURN_DURATION)),
        combustible=bool(_get(prim, T.FUEL_COMBUSTIBLE)),
        face_polygon=poly,
    )


def _resolve_field_file(field: Usd.Prim, time: Usd.TimeCode) -> str:
    asset = UsdVol.OpenVDBAsset(field).GetFilePathAttr().Get(time)
    if asset is None:
        return ""
    return asset.resolvedPath or ""


def read_volume(prim: Usd.Prim, time: Usd.TimeCode = Usd.TimeCode.Default()) -> FuelVolume:
    """A Volume prim with FireFuelAPI -> :class:`FuelVolume` (density grid from its VDB field)."""
    from usdfire.stage import files

    path = str(prim.GetPath())
    field_name = _get(prim, T.FUEL_DENSITY_FIELD) or "density"
    targets = relationship_targets(prim, f"field:{field_name}")
    field = prim.GetStage().GetPrimAtPath(targets[0])
    file_path = _resolve_field_file(field, time)
    if not file_path:
        raise StageError([Problem(str(field.GetPath()), "filePath",
                                  f"the VDB of field {field_name!r} of {path} does not resolve")])
    grid_name = UsdVol.OpenVDBAsset(field).GetFieldNameAttr().Get() or field_name
    g = files.read_vdb_grid(file_path, str(field.GetPath()), "filePath", str(grid_name))
    m = world_matrix(prim, time) @ g.index_to_world
    return FuelVolume(path=path, name=prim.GetName(), density=g.data.astype(np.float32),
                      index_to_world=m, isovalue=float(_get(prim, T.FUEL_ISOVALUE)),
                      burn_duration=float(_get(prim, T.FUEL_BURN_DURATION)),
                      fuel_density=float(_get(prim, T.FUEL_DENSITY)),
                      oxygen=float(_get(prim, T.FUEL_OXYGEN)),
                      combustible=bool(_get(prim, T.FUEL_COMBUSTIBLE)),
                      field_path=str(field.GetPath()), file_path=file_path)


def voxelize_mesh(fuel: FuelMesh, voxel_size: float) -> FuelVolume:
    """A closed surface fuel -> a voxel fuel: fractional occupancy (1 inside, 0 outside,
    a ramp across the surface) from :func:`usdfire.fields.voxelize.voxelize_mesh`.

    Raises :class:`StageError` naming the prim and ``fire:fuel:voxelSize`` when
    the mesh is not watertight (its inside is undefined).
    """
    from usdfire.fields.voxelize import voxelize_mesh as occupancy   # lazy: trimesh is slow to import

    try:
        dense, m = occupancy(fuel.points, fuel.faces, voxel_size)
    except ValueError as exc:
        raise StageError([Problem(fuel.path, T.FUEL_VOXEL_SIZE,
                                  f"value {voxel_size:g} asks to burn this mesh as a volume, but "
                                  f"{exc}".replace("voxelize_mesh: ", ""))]) from None
    return FuelVolume(path=fuel.path, name=fuel.name, density=dense, index_to_world=m, isovalue=0.5,
                      burn_duration=fuel.burn_duration, fuel_density=float(np.mean(fuel.density)),
                      oxygen=float(np.mean(fuel.oxygen)), combustible=fuel.combustible)


def _closest_on_mesh(fuel: FuelMesh, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    tm = trimesh.Trimesh(fuel.points, fuel.faces, process=False)
    closest, _dist, tri = trimesh.proximity.closest_point(tm, pts)
    return np.asarray(closest, dtype=np.float64), np.asarray(tri, dtype=np.int64)


def read_ignition(prim: Usd.Prim, fuels: dict[str, FuelMesh], default_time_code: float,
                  fps: float, volumes: dict[str, FuelVolume] | None = None) -> Ignition:
    """Seeds to world space, then projected onto their target (meshes; volumes keep them,
    carried to the start pose of a moving volume, where the voxel fire burns it)."""
    target = str(relationship_targets(prim, T.IGNITION_TARGET)[0])
    local = np.asarray(_get(prim, T.IGNITION_POINTS), dtype=np.float64).reshape(-1, 3)
    t = _get(prim, T.IGNITION_TIME)
    t = default_time_code if t is None else float(t)
    # where the seeds are when they ignite (an ignition may be carried by an animated parent)
    world = transform_points(world_matrix(prim, Usd.TimeCode(t)), local)
    if target in fuels and fuels[target].motion is not None:
        # projected onto the surface as posed at the ignition's time, then carried to
        # the same (face, barycentric) point of the start pose the solvers walk on
        from dataclasses import replace

        fuel = fuels[target]
        posed = replace(fuel, points=fuel.points_at((t - default_time_code) / fps))
        surf_t, faces = _closest_on_mesh(posed, world)
        tri = posed.points[posed.faces[faces]]
        from trimesh.triangles import points_to_barycentric

        bary = points_to_barycentric(tri, surf_t)
        surf = np.einsum("nk,nkd->nd", bary, fuel.points[fuel.faces[faces]])
    elif target in fuels:
        surf, faces = _closest_on_mesh(fuels[target], world)
    else:
        surf, faces = world.copy(), np.full(len(world), -1, dtype=np.int64)
        vol = (volumes or {}).get(target)
        if vol is not None and vol.motion is not None:
            back = np.linalg.inv(vol.motion.matrix_at((t - default_time_code) / fps))
            surf = transform_points(back, world)
    # seconds since the simulation's start (default_time_code), see usdfire.model.FrameClock
    return Ignition(path=str(prim.GetPath()), target=target, points=world, surface_points=surf,
                    faces=faces, time=(t - default_time_code) / fps)


def read_wind(prim: Usd.Prim, info: StageInfo, seed: int, origin_code: float = 0.0) -> WindBasis:
    """A FireWind prim -> :class:`WindBasis` in world space, stage units/s, seconds
    since the time code ``origin_code`` (the simulation's start)."""
    m = world_matrix(prim, Usd.TimeCode.Default())
    d = np.asarray(_get(prim, T.WIND_DIRECTION), dtype=np.float64) @ m[:3, :3].T
    d = d / np.linalg.norm(d)
    attr = prim.GetAttribute(T.WIND_SPEED)
    times = attr.GetTimeSamples()
    if times:
        speed_t = (np.asarray(times, dtype=np.float64) - origin_code) / info.time_codes_per_second
        speed_v = np.asarray([attr.Get(t) for t in times], dtype=np.float64)
    else:
        speed_t, speed_v = np.zeros(1), np.asarray([attr.Get()], dtype=np.float64)
    mpu = info.meters_per_unit
    kind = _get(prim, T.WIND_TYPE)
    grid = grid_m = None
    file_path = ""
    if kind == "field":
        from usdfire.stage import files

        file_path = _get(prim, T.WIND_FILE).resolvedPath
        name = _get(prim, T.WIND_FIELD_NAME)
        g = files.read_vdb_grid(file_path, str(prim.GetPath()), T.WIND_FILE, name)
        if g.data.ndim != 4:
            raise StageError([Problem(str(prim.GetPath()), T.WIND_FIELD_NAME,
                                      f"grid {name!r} in {file_path} is not a vec3 grid")])
        # stored in stage units/s (the schema's convention, that of usdfire's own vel grids);
        # wind = grid * speed / (1 m/s) = (grid * mpu) * b_i(t), b_i in stage units/s
        grid = g.data * np.float32(mpu)
        grid_m = g.index_to_world
    return WindBasis(path=str(prim.GetPath()), type=kind, origin=m[:3, 3].copy(), direction=d,
                     speed_times=speed_t, speed_values=speed_v / mpu,
                     radius=float(_get(prim, T.WIND_RADIUS)),
                     frequency=float(_get(prim, T.WIND_FREQUENCY)) * mpu,
                     seed=seed, grid=grid, grid_index_to_world=grid_m, field_file=file_path)


def read_settings(sim: Usd.Prim | None, info: StageInfo) -> Settings:
    """FireSimulation attributes (or schema fallbacks when there is none), units converted."""
    if sim is None:
        get = schema_fallback
        path = ""
    else:
        get = lambda name: _get(sim, name)  # noqa: E731
        path = str(sim.GetPath())
    mpu = info.meters_per_unit
    start = get(T.SIM_START)
    end = get(T.SIM_END)
    lo, hi = get(T.FLUID_DOMAIN_MIN), get(T.FLUID_DOMAIN_MAX)
    return Settings(
        path=path,
        start_time_code=info.start_time_code if start is None else float(start),
        end_time_code=info.end_time_code if end is None else float(end),
        time_codes_per_second=info.time_codes_per_second,
        seed=int(get(T.SIM_SEED)),
        spread_speed=float(get(T.SPREAD_SPEED)) / mpu,
        spread_wind_factor=float(get(T.SPREAD_WIND_FACTOR)),
        spread_slope_factor=float(get(T.SPREAD_SLOPE_FACTOR)),
        flames_enabled=bool(get(T.FLAMES_ENABLED)),
        flames_density=float(get(T.FLAMES_DENSITY)) * mpu * mpu,
        flames_segments=int(get(T.FLAMES_SEGMENTS)),
        flames_lifetime=float(get(T.FLAMES_LIFETIME)),
        flames_peak_length=float(get(T.FLAMES_PEAK_LENGTH)) / mpu,
        flames_detach_rate=float(get(T.FLAMES_DETACH_RATE)),
        flames_buoyancy=float(get(T.FLAMES_BUOYANCY)) / mpu,
        fluid_enabled=bool(get(T.FLUID_ENABLED)),
        fluid_resolution=tuple(int(r) for r in get(T.FLUID_RESOLUTION)),
        fluid_boundary=str(get(T.FLUID_BOUNDARY)),
        fluid_viscosity=float(get(T.FLUID_VISCOSITY)) / (mpu * mpu),
        fluid_buoyancy=float(get(T.FLUID_BUOYANCY)) / mpu,
        fluid_cooling=float(get(T.FLUID_COOLING)),
        fluid_ambient_temperature=float(get(T.FLUID_AMBIENT)),
        fluid_heat_rate=float(get(T.FLUID_HEAT_RATE)),
        fluid_smoke_rate=float(get(T.FLUID_SMOKE_RATE)),
        fluid_domain_min=None if lo is None else np.asarray(lo, dtype=np.float64),
        fluid_domain_max=None if hi is None else np.asarray(hi, dtype=np.float64),
        # read() has run check() on the stage already (and the solvers do not use the look)
        look=read_look(sim, validate=False),
    )


def read(source: str | Path | Usd.Stage, sim_path: str | None = None,
         strict: bool = False, *, force: bool = False) -> SimInputs:
    """Validate a stage and turn it into :class:`SimInputs`. Raises :class:`StageError`.

    ``strict``: UsdValidation findings outside the fire setup are errors too.
    A run whose preflight estimate exceeds the available memory is refused
    (``force`` overrides); see :func:`read_with_estimate`.
    """
    return read_with_estimate(source, sim_path, strict=strict, force=force)[0]


def read_run(source: str | Path | Usd.Stage, sim_path: str | None = None,
             strict: bool = False, *, force: bool = False):
    """(:class:`SimInputs`, :class:`usdfire.solver_params.RunParams`): :func:`read`, and every
    solver's params built from the settings the validation pass has just checked."""
    from usdfire.solver_params import build

    inputs = read(source, sim_path, strict=strict, force=force)
    return inputs, build(inputs, checked=True)


def _volume_spec(prim: Usd.Prim, mesh: FuelMesh | None, voxel: float):
    """World bounds and voxel size of a voxel fuel, from its mesh or its VDB's metadata (no voxels read)."""
    from usdfire.preflight import VolumeSpec
    from usdfire.stage import files

    if mesh is not None:
        lo, hi = mesh.points.min(0), mesh.points.max(0)
        return VolumeSpec(tuple(lo), tuple(hi), voxel, voxelized=True)
    field_name = _get(prim, T.FUEL_DENSITY_FIELD) or "density"
    field = prim.GetStage().GetPrimAtPath(relationship_targets(prim, f"field:{field_name}")[0])
    file_path = _resolve_field_file(field, Usd.TimeCode.Default())
    grid_name = UsdVol.OpenVDBAsset(field).GetFieldNameAttr().Get() or field_name
    g = files.vdb_grid_info(file_path, str(field.GetPath()), "filePath")[str(grid_name)]
    ijk = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.float64)
    corners = np.asarray(g.index_lo) + ijk * (np.asarray(g.shape) - 1)
    local = np.asarray(g.origin) + corners * np.asarray(g.voxel_size)
    world = transform_points(world_matrix(prim, Usd.TimeCode.Default()), local)
    scale = float(np.linalg.norm(world_matrix(prim, Usd.TimeCode.Default())[:3, 0]))
    return VolumeSpec(tuple(world.min(0)), tuple(world.max(0)), float(g.voxel_size[0]) * scale)


def _wind_grid_voxels(prim: Usd.Prim) -> int:
    """Dense voxel count of a ``field`` wind's grid, from its VDB's metadata."""
    from usdfire.stage import files

    info = files.vdb_grid_info(_get(prim, T.WIND_FILE).resolvedPath, str(prim.GetPath()), T.WIND_FILE)
    return info[_get(prim, T.WIND_FIELD_NAME)].dense_voxels


def _surface_area(fuel: FuelMesh) -> float:
    a, b, c = (fuel.points[fuel.faces[:, i]] for i in range(3))
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def _moving_fuels(fuel_prims, settings: Settings) -> tuple[dict, float]:
    """({path: (prim, kind)} of the fuel meshes that move over the run, bytes their pose
    tables will take); StageError for the ones that cannot move that way
    (:func:`usdfire.stage.rigid.motion_problems`)."""
    from usdfire.stage.posed import local_points, motion_kind, sample_codes
    from usdfire.stage.rigid import motion_problems

    start, end = settings.start_time_code, settings.end_time_code
    problems = motion_problems(fuel_prims, start, end)
    if problems:
        raise StageError(problems)
    moving, nbytes = {}, 0.0
    for p in fuel_prims:
        kind = motion_kind(p) if p.IsA(UsdGeom.Mesh) else "static"
        if kind != "static" and not float(_get(p, T.FUEL_VOXEL_SIZE) or 0.0) > 0:   # rigid: stage.rigid
            n = len(local_points(p, start))
            moving[str(p.GetPath())] = (p, kind)
            nbytes += 24.0 * n * len(sample_codes(p, kind, start, end, n))
    return moving, nbytes


def read_with_estimate(source: str | Path | Usd.Stage, sim_path: str | None = None,
                       strict: bool = False, *, force: bool = False):
    """(:class:`SimInputs`, :class:`usdfire.preflight.Estimate`) of a stage.

    Order: :func:`check` (every error reported at once), surface meshes (cheap),
    the preflight estimate from mesh bounds and VDB metadata, and only then the
    voxel grids (voxelized meshes, VDB fuels) and wind fields. Over the available
    memory and not ``force``: :class:`StageError` with the numbers, before any
    grid is allocated.
    """
    from usdfire import preflight

    stage = source if isinstance(source, Usd.Stage) else open_stage(source)
    problems = errors(check(stage, sim_path, strict=strict))
    if problems:
        raise StageError(problems)
    info = stage_info(stage)
    sim = find_simulation(stage, sim_path)
    settings = read_settings(sim, info)
    fuel_prims, ignition_prims, wind_prims = participants(stage, sim)
    meshes: dict[str, FuelMesh] = {}
    voxel_sizes: dict[str, float] = {}
    moving, motion_bytes = _moving_fuels(fuel_prims, settings)
    for prim in fuel_prims:
        if prim.IsA(UsdGeom.Mesh):
            meshes[str(prim.GetPath())] = read_mesh(prim, Usd.TimeCode(settings.start_time_code))
            voxel_sizes[str(prim.GetPath())] = float(_get(prim, T.FUEL_VOXEL_SIZE) or 0.0)
    surface = [m for p, m in meshes.items() if voxel_sizes[p] <= 0]
    specs = [_volume_spec(p, meshes.get(str(p.GetPath())), voxel_sizes.get(str(p.GetPath()), 0.0))
             for p in fuel_prims if not (p.IsA(UsdGeom.Mesh) and voxel_sizes[str(p.GetPath())] <= 0)]
    clock_frames = len(SimInputs(stage=info, settings=settings).clock.codes)
    est = preflight.estimate(
        frames=clock_frames, fps=info.time_codes_per_second,
        surface_vertices=[m.vertex_count for m in surface], surface_area=sum(map(_surface_area, surface)),
        flames_enabled=settings.flames_enabled, flames_density=settings.flames_density,
        flames_segments=settings.flames_segments, flames_lifetime=settings.flames_lifetime,
        volumes=specs, fluid_enabled=settings.fluid_enabled, fluid_resolution=settings.fluid_resolution,
        wind_grid_voxels=[_wind_grid_voxels(p) for p in wind_prims if _get(p, T.WIND_TYPE) == "field"],
        motion_bytes=motion_bytes,
        available_bytes=preflight.available_memory())
    if est.over_memory and not force:
        raise StageError([Problem(settings.path or "/", "", est.refusal())])
    from usdfire.stage.posed import read_motion
    from usdfire.stage.rigid import read_rigid_motion

    for path, (prim, _kind) in moving.items():     # the posed surfaces, once the memory is known
        meshes[path].motion = read_motion(prim, settings.start_time_code, settings.end_time_code,
                                          settings.time_codes_per_second)
    fuels: list[FuelMesh] = []
    volumes: list[FuelVolume] = []
    for prim in fuel_prims:
        path = str(prim.GetPath())
        if path in meshes:
            if voxel_sizes[path] > 0:
                volumes.append(voxelize_mesh(meshes[path], voxel_sizes[path]))
            else:
                fuels.append(meshes[path])
        else:
            volumes.append(read_volume(prim, Usd.TimeCode(settings.start_time_code)))
        if path not in meshes or voxel_sizes[path] > 0:
            volumes[-1].motion = read_rigid_motion(prim, settings.start_time_code,
                                                   settings.end_time_code,
                                                   settings.time_codes_per_second)
    by_path = {f.path: f for f in fuels}
    ignitions = [read_ignition(p, by_path, settings.start_time_code, info.time_codes_per_second,
                               {v.path: v for v in volumes})
                 for p in ignition_prims]
    winds = [read_wind(p, info, settings.seed + i, settings.start_time_code)
             for i, p in enumerate(wind_prims)]
    return SimInputs(stage=info, settings=settings, fuels=fuels, volumes=volumes,
                     ignitions=ignitions, winds=winds), est
