"""Surface-fuel fire spread over a frame range: SimInputs in, fronts + ignition times out.

:func:`simulate` runs every surface fuel of ``inputs.fuels`` from its ignitions
over ``inputs.clock`` and writes, per docs/outputs.md:

* ``sink.curves(fronts_path(fuel.path), time_code, points, counts, wrap="periodic",
  widths=front_width(fuel))`` (one constant width, stage units) once per frame:
  every closed boundary polyline of the burning region (the name comes from the
  fuel's full path, :mod:`usdfire.output_names`);
* ``sink.vertex_primvar(fuel.path, "fire:ignitionTime", codes)`` once at the end:
  the arrival time of every mesh vertex in time codes (+inf = never reached);
* ``sink.arrival_lattice(fuel.path, level, codes)`` once at the end, for meshes
  whose faces are larger than the front's detail length
  (:func:`usdfire.fields.arrival.choose_level` > 1): the arrival time on a lattice
  inside every triangle (:mod:`usdfire.surface.burnt_region`), so the burnt
  region is exact inside faces that no vertex of the front has reached.

On such coarse meshes the front's vertex spacing, sub-step and seed circle follow
the detail length instead of the (large) face size, so a fire smaller than a face
has a front from its first sub-step.

Sub-steps inside a frame keep every front vertex moving at most CFL * h per step
(h = local mean edge length); ignitions are step boundaries.

A moving fuel (``fuel.motion``: transformed, deforming or skinned) is walked on
its start pose as (face, barycentric) points and measured and written on its
pose at each sub-step and frame (:mod:`usdfire.surface.posed`); the arrival
field is per mesh vertex, so ``fire:ignitionTime`` rides the posed surface too.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdfire.fields.arrival import DETAIL_OF_DIAGONAL, ArrivalLattice, choose_level
from usdfire.model import FuelMesh, OutputSink, SimInputs
from usdfire.output_names import fronts_path
from usdfire.surface.burnt_region import LatticeStamper
from usdfire.surface.front_drjit import make_front_solver
from usdfire.fields.speed import SpeedModel
from usdfire.surface.params import SurfaceParams
from usdfire.surface.posed import PosedSurface
from usdfire.surface.topology import MeshTopology, build_topology


@dataclass
class FrontFrame:
    """The front at one written frame."""

    time_code: float
    seconds: float
    points: np.ndarray   #: (P, 3) world positions
    counts: np.ndarray   #: (C,) vertices per closed polyline


@dataclass
class SurfaceResult:
    """Result of one surface fuel."""

    fuel: FuelMesh
    arrival_time: np.ndarray       #: (V,) seconds, +inf where never reached
    fronts: list[FrontFrame] = field(default_factory=list)
    topology: MeshTopology | None = None
    #: arrival times (seconds) inside every triangle of ``fuel.faces`` (input order)
    lattice: ArrivalLattice | None = None
    vertex_steps: int = 0
    substeps: int = 0


def vertex_fuel_term(fuel: FuelMesh) -> np.ndarray:
    """F = rho * O per vertex (0 everywhere if not combustible); one value per vertex, each
    in range (checked when the stage was read, or by :func:`usdfire.solver_params.check`)."""
    V = fuel.vertex_count
    for name, arr in (("primvars:fire:fuelDensity", fuel.density), ("primvars:fire:oxygen", fuel.oxygen)):
        a = np.asarray(arr, dtype=np.float64)
        if a.shape != (V,):
            raise ValueError(f"{fuel.path}: {name} has {a.size} values, expected one per vertex ({V})")
    if not fuel.combustible:
        return np.zeros(V)
    return np.asarray(fuel.density, dtype=np.float64) * np.asarray(fuel.oxygen, dtype=np.float64)


def simulate_fuel(fuel: FuelMesh, ignitions, speed: SpeedModel, frame_seconds: np.ndarray,
                  frame_codes: np.ndarray | None = None,
                  max_substeps_per_frame: int = 100000,
                  lattice_level: int | None = None, front_backend: str = "auto") -> SurfaceResult:
    """Spread fire over one mesh; ``ignitions`` are :class:`usdfire.model.Ignition` s.

    ``lattice_level``: the arrival lattice's level (default: chosen from the mesh,
    :func:`usdfire.fields.arrival.choose_level`). ``front_backend``: "auto" (Dr.Jit on
    large static meshes), "numpy" or "drjit" (:func:`usdfire.surface.front_drjit.make_front_solver`)."""
    topo = build_topology(fuel.points, fuel.faces, fuel.path)
    detail = DETAIL_OF_DIAGONAL * _diagonal(fuel.points)
    level = choose_level(fuel.points, fuel.faces, detail) if lattice_level is None else int(lattice_level)
    stamper = LatticeStamper(topo.tri, topo.points, topo.adj, level)
    fuel_v = vertex_fuel_term(fuel)
    frame_seconds = np.asarray(frame_seconds, dtype=np.float64)
    if frame_codes is None:
        frame_codes = frame_seconds
    seeds = []
    for ig in ignitions:
        fcs = np.asarray(ig.faces, dtype=np.int64).ravel()
        pts = np.asarray(ig.surface_points, dtype=np.float64).reshape(-1, 3)
        if fcs.size != pts.shape[0]:
            raise ValueError(f"{ig.path}: fire:points projected to {pts.shape[0]} points "
                             f"but {fcs.size} faces")
        bad = (fcs < 0) | (fcs >= topo.n_faces)
        if bad.any():
            raise ValueError(f"{ig.path}: fire:points seed {int(np.argmax(bad))} projects to face "
                             f"{int(fcs[bad][0])}, not a face of {fuel.path} ({topo.n_faces} faces)")
        seeds += [(float(ig.time), int(f), p) for f, p in zip(fcs, pts)]
    seeds.sort(key=lambda s: s[0])
    t0 = min([frame_seconds[0]] + [s[0] for s in seeds])
    pose = PosedSurface(topo, fuel.motion) if fuel.motion is not None else None
    solver = make_front_solver(topo, fuel_v, speed, t0=t0, pose=pose, backend=front_backend)
    if detail > 0:
        solver.spacing_h = np.minimum(topo.h, detail)
    # each seed's circle appears at t_ignite + tau0 (pending events, sorted)
    events = []
    for t_ig, f, p in seeds:
        seed = solver.prepare_seed(f, p, t_ig)
        if seed is not None and np.isfinite(seed.time):
            events.append((seed.time, seed))
    events.sort(key=lambda e: e[0])
    result = SurfaceResult(fuel=fuel, arrival_time=solver.arrival, topology=topo)
    ev = 0
    eps = 1e-12 * max(1.0, abs(frame_seconds[-1]))
    for code, tf in zip(frame_codes, frame_seconds):
        for _ in range(max_substeps_per_frame):
            while ev < len(events) and events[ev][0] <= solver.t + eps:
                seed = events[ev][1]
                solver.add_seed(seed)
                w = seed.walk
                stamper.seed(w.face, w.point, float(w.distances.min()), w.t_ignite, float(w.speeds.max()))
                ev += 1
            if solver.t >= tf - eps:
                break
            t_next = tf
            if ev < len(events):
                t_next = min(t_next, events[ev][0])
            t_next = min(t_next, solver.t + solver.max_dt())
            solver.step(t_next - solver.t)
            result.substeps += 1
            if stamper.active and solver.n:
                # the lattice lives on the topology: stamped from the start-pose positions
                nrm, s = solver._normals_speeds()     # cached: the next max_dt reuses them
                stamper.stamp(solver.t, solver.pos, solver.face, nrm, s)
        pts, counts = _with_growing_seeds(solver.curves(float(tf)), events[ev:], float(tf), pose)
        result.fronts.append(FrontFrame(time_code=float(code), seconds=float(tf),
                                        points=pts, counts=counts))
    result.arrival_time = solver.arrival
    if stamper.active and solver.n:
        nrm, s = solver._normals_speeds()
        stamper.stamp(solver.t, solver.pos, solver.face, nrm, s, ahead=True)
    result.lattice = stamper.finish(solver.arrival, topo.flipped)
    result.vertex_steps = solver.vertex_steps
    return result


#: width of a drawn front, as a fraction of its mesh's bounding-box diagonal
FRONT_WIDTH_OF_DIAGONAL = 0.004


def _with_growing_seeds(curves, pending, t: float, pose: PosedSurface | None = None):
    """The front curves plus the circle of every seed ignited by ``t`` (seconds) whose
    solver circle does not exist yet (it appears at ``Seed.time``): its radius grows at
    the seed's speed per direction, r_k = s_k (t - t_ignite), so a frame between the
    ignition and the seed's first sub-step still shows the fire. On a moving fuel the
    circle is carried by its seed face's pose (it is a fraction of a face across)."""
    pts, counts = curves
    extra_p, extra_c = [pts], [counts]
    for _, seed in pending:
        w = seed.walk
        if w.t_ignite < t < seed.time:
            ring = w.point + w.directions * (w.speeds * (t - w.t_ignite))[:, None]
            if pose is not None:
                ring = pose.place(np.full(len(ring), w.face), ring, t)
            extra_p.append(ring)
            extra_c.append(np.array([len(ring)], dtype=np.int64))
    if len(extra_p) == 1:
        return pts, counts
    return np.vstack(extra_p), np.concatenate(extra_c).astype(np.int64)


def _diagonal(points) -> float:
    """Bounding-box diagonal of a point set (stage units; 0 when empty)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))) if len(pts) else 0.0


def front_width(fuel) -> float:
    """Width (stage units) of a fuel's front curves in a viewer: 0.4 % of the mesh's
    bounding-box diagonal (world space), so a metre-sized mesh in cm and in m shows
    the same line; > 0 for any mesh with extent."""
    diag = _diagonal(fuel.points)
    motion = getattr(fuel, "motion", None)
    if motion is not None:            # the largest pose (a growing mesh), not its travel
        ext = motion.points.max(axis=1) - motion.points.min(axis=1)
        diag = float(np.linalg.norm(ext, axis=1).max())
    return FRONT_WIDTH_OF_DIAGONAL * diag if diag > 0 else 1e-3


def simulate(inputs: SimInputs, params: SurfaceParams, sink: OutputSink) -> dict[str, SurfaceResult]:
    """Run every surface fuel; write fronts per frame and ignition times. Keyed by fuel path.

    ``params``: built from the checked ``fire:spread:*`` settings
    (:meth:`usdfire.surface.params.SurfaceParams.from_settings`).
    """
    speed = SpeedModel.from_params(params.spread, inputs)
    clock = inputs.clock
    out = {}
    for fuel in inputs.fuels:
        res = simulate_fuel(fuel, inputs.ignitions_of(fuel.path), speed, clock.seconds, clock.codes)
        width = front_width(fuel)
        for fr in res.fronts:
            sink.curves(fronts_path(fuel.path, fuel.name), fr.time_code, fr.points, fr.counts,
                        wrap="periodic", widths=width)
        codes = np.where(np.isfinite(res.arrival_time), clock.to_code(res.arrival_time), np.inf)
        sink.vertex_primvar(fuel.path, "fire:ignitionTime", codes)
        if res.lattice is not None and res.lattice.level > 1:
            lat = res.lattice.converted(clock.to_code)
            sink.arrival_lattice(fuel.path, lat.level, lat.values)
        out[fuel.path] = res
    return out
