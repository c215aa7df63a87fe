"""Voxel on Fire driver: ``simulate(inputs, params, sink) -> VoxelResult``.

Per sub-step (the front moves at most half a voxel per sub-step), in order:

1. LBM wind: the heat field's buoyancy and the current solids, advance the
   lattice by dt (usdfire.voxel.wind). Unbounded uniform ``FireWind`` prims
   are its free stream through the domain faces; the other wind bases are
   superposed on its velocity wherever the wind is read (:func:`_local_wind`);
2. ignitions due in this sub-step (``FireIgnition`` prims targeting a volume);
3. front points: move on the isosurface, stamp burn times, die on merging,
   respawn on the burnt region's boundary, thin (usdfire.voxel.front);
4. consumption and exposure of the fuel below (usdfire.voxel.consume);
5. heat: fluid voxels next to burning voxels are set to the flame temperature,
   the field is advected by the wind (semi-Lagrangian, trilinear) and cools
   exponentially;
6. flame particles: emit, advect, age (usdfire.voxel.particles).

Once per frame: the distance field is updated locally where material changed,
the LBM solids follow the material, and the outputs are written:
``Burn/<name>`` (named from the fuel's full path, :mod:`usdfire.output_names`; remaining
density, in the volume's own density units, on
the simulation grid), ``Particles`` (widths, ``fire:age`` s,
``fire:temperature`` K) and ``FrontPoints/<name>``. The particles of every
written frame are also kept in ``VoxelResult.particle_frames`` (one
:class:`usdfire.voxel.particles.ParticleFrame` per frame, float32 copies) so the
smoke/heat solver can use them as emitters (:mod:`usdfire.sources`).

Volume fuels on an animated transform burn in their start pose (the fuel
frame, :mod:`usdfire.voxel.moving`): the wind is the world wind relative to
the moving fuel, turned into that frame, and every output (the ``Burn``
grids, front points, particles and the particle frames handed to the smoke
solver) is carried to the world by the fuel's pose at its frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.ndimage import map_coordinates

from usdfire.fields.wind import user_wind
from usdfire.model import OutputSink, SimInputs
from usdfire.fields.speed import SpeedModel
from usdfire.output_names import burn_path, front_points_path
from usdfire.voxel import consume as cons
from usdfire.voxel import front as fr
from usdfire.voxel import particles as pt
from usdfire.fields.distance import compute_distance, update_distance
from usdfire.voxel.domain import ISO, VoxelDomain, build_domain
from usdfire.voxel.moving import FuelFrame, shared_motion
from usdfire.voxel.params import VoxelParams
from usdfire.voxel.wind import LBMWind


@dataclass
class VoxelResult:
    domain: VoxelDomain
    ignition_time: np.ndarray          #: (nx,ny,nz) seconds, inf = never ignited
    material: np.ndarray               #: final normalised combustible density
    front_counts: list[int] = field(default_factory=list)
    particle_counts: list[int] = field(default_factory=list)
    lbm_steps: int = 0
    max_wind: float = 0.0              #: largest |u| seen, stage units/s
    #: one per written frame, in clock order: the flame particles then (world
    #: positions in stage units, velocities in stage units/s, temperatures in K;
    #: a moving fuel's particles carried to the world by its pose then)
    particle_frames: list[pt.ParticleFrame] = field(default_factory=list)


def _is_free_stream(w) -> bool:
    """An unbounded uniform ``FireWind``: it drives the lattice through the domain faces."""
    return w.type == "uniform" and not w.radius > 0


def _uniform_wind(inputs: SimInputs, t: float) -> np.ndarray:
    """The free stream u∞(t), stage units/s: the sum of the unbounded uniform winds."""
    u = np.zeros(3)
    for w in inputs.winds:
        if _is_free_stream(w):
            u += np.asarray(w.direction, float) * float(w.strength(t))
    return u


def _local_wind(winds: list, x: np.ndarray, t: float) -> np.ndarray:
    """Σ b_i V_i(x, t) of the other winds (vortex, radial, turbulence, field, bounded
    uniform), stage units/s at world points x (N, 3).

    The lattice's inflow can only carry a free stream, so these bases are
    superposed on the LBM velocity where the fire reads the wind (front speed,
    particles, heat advection). They do not see the obstacles: near a surface
    they blow through it where the LBM wind would go around.
    """
    return user_wind(winds, x, t)


def _advect_heat(T: np.ndarray, u: np.ndarray, dt: float, h: float) -> np.ndarray:
    idx = np.indices(T.shape).astype(np.float64)
    back = idx - np.moveaxis(u, -1, 0) * (dt / h)
    return map_coordinates(T, back.reshape(3, -1), order=1, mode="nearest").reshape(T.shape)


def _neighbours6(mask: np.ndarray) -> np.ndarray:
    p = np.pad(mask, 1)
    out = np.zeros_like(mask)
    for a in range(3):
        for s in (-1, 1):
            sl = [slice(1, 1 + m) for m in mask.shape]
            sl[a] = slice(1 + s, 1 + s + mask.shape[a])
            out |= p[tuple(sl)]
    return out


def simulate(inputs: SimInputs, params: VoxelParams, sink: OutputSink) -> VoxelResult:
    """Burn every ``inputs.volumes`` entry over ``inputs.clock``, writing to ``sink``.

    ``params``: :meth:`usdfire.voxel.params.VoxelParams.from_settings` (checked settings).
    """
    prm = params
    clock = inputs.clock
    mpu = float(inputs.stage.meters_per_unit)
    dom = build_domain(inputs.volumes, padding=prm.padding, voxel_size=prm.voxel_size)
    h = dom.h
    shape = dom.shape
    initial = dom.material.copy()
    t_ign = np.full(shape, np.inf)
    stamp_owner = np.full(shape, -1, np.int64)
    fuel_mask = (dom.owner >= 0) & (dom.material > 0) & (dom.fuel > 0)
    rng = np.random.default_rng(int(prm.seed))

    dfield = compute_distance(dom.material, ISO, h, band=prm.band_voxels * h)
    d_ref = dom.material.copy()

    speed_model = SpeedModel.from_params(prm.spread, inputs)
    g = np.asarray(inputs.gravity, float)
    times = clock.seconds
    frame = FuelFrame(shared_motion(dom.volumes))
    centre = dom.to_world(0.5 * (np.array(shape) - 1))

    def free_stream(t):
        """The lattice's free stream: the unbounded uniform winds relative to the fuel."""
        return frame.relative_free_stream(_uniform_wind(inputs, t), centre, t)

    u_inf = free_stream(float(times[0]))
    wind_peak = max([np.linalg.norm(free_stream(float(t))) for t in times] + [0.0])
    speed_scale = max(wind_peak, prm.buoyant_speed / mpu)
    lbm = LBMWind(shape, h, dom.solid(), u_inf, g, speed_scale, tau=prm.tau,
                  u_lat_max=prm.u_lattice_max, buoyancy=prm.buoyancy)
    local = [w for w in inputs.winds if not _is_free_stream(w)]

    def wind_at(idx):
        """LBM wind + the local winds (stage units/s) at fractional voxel indices (N, 3)."""
        u = lbm.sample(idx)
        if local and idx.shape[0]:
            x = frame.to_world(dom.to_world(idx), t_now)
            u = u + frame.vec_to_frame(_local_wind(local, x, t_now), t_now)
        return u

    grid_world = dom.to_world(np.indices(shape).reshape(3, -1).T) if local else None
    local_grid = None
    speed_model.wind = lambda x, t: wind_at(dom.to_index(x))

    def speed_fn(pos, dirs):
        vox = np.clip(np.rint(pos).astype(np.int64), 0, np.array(shape) - 1)
        fuel = dom.fuel[vox[:, 0], vox[:, 1], vox[:, 2]].astype(float)
        # wind read 1.5 voxels out in the air: at the no-slip wall itself it is 0
        out = pos + 1.5 * fr.outward_normal(dfield.D, pos, h)
        return speed_model.speed(fuel, dom.to_world(out), dirs, t_now)

    T = np.full(shape, prm.t_ambient)
    front = fr.FrontPoints.empty()
    parts = pt.Particles()
    res = VoxelResult(domain=dom, ignition_time=t_ign, material=dom.material)
    pending = []
    names = {v.path: k for k, v in enumerate(dom.volumes)}
    for ig in inputs.ignitions:
        if ig.target in names:
            k = names[ig.target]
            if not dom.volumes[k].combustible:
                continue
            pending.append((float(ig.time), dom.to_index(ig.surface_points
                                                         if ig.surface_points.size else ig.points)))
    pending.sort(key=lambda x: x[0])

    t_now = float(times[0])
    s_cap = speed_model.base * 20.0 + 1e-12
    for fi, code in enumerate(clock.codes):
        t_end = float(times[fi])
        span = t_end - t_now
        nsub = int(np.clip(np.ceil(span * s_cap / (0.5 * h)), 1 if span > 0 else 0,
                           prm.max_substeps))
        if local:       # the heat field's share of the local winds, once per frame
            local_grid = frame.vec_to_frame(_local_wind(local, frame.to_world(grid_world, t_now),
                                                        t_now), t_now).reshape(shape + (3,))
        for _ in range(nsub):
            dt = span / nsub
            # 1. wind
            lbm.set_free_stream(free_stream(t_now))
            excess = np.where(dom.solid(), 0.0, (T - prm.t_ambient) / prm.t_ambient)
            lbm.set_heat(excess.astype(np.float32))
            res.lbm_steps += lbm.advance(dt)
            t_now += dt
            # 2. ignitions
            while pending and pending[0][0] <= t_now:
                _, seeds = pending.pop(0)
                fr.ignite(front, dfield.D, h, seeds, t_now, t_ign, stamp_owner, fuel_mask)
            # 3. front
            ignited = np.isfinite(t_ign)
            away = fr.away_from_burnt(ignited)
            fr.advance(front, dfield.D, h, dt, t_now, wind_at, speed_fn, t_ign, stamp_owner,
                       fuel_mask, away, speed_model.wind_factor, speed_model.wind_ref)
            surface = dfield.cls == 1
            fr.fill_holes(t_ign, surface, fuel_mask, t_now)
            fr.respawn(front, dfield.D, h, t_ign, surface, fuel_mask, away)
            fr.thin(front)
            # 4. consumption
            cons.consume(dom.material, initial, dom.burn_duration, t_ign, t_now, dt)
            cons.expose(dom.material, initial, t_ign, fuel_mask, t_now)
            fuel_mask &= dom.material > 0
            # 5. heat
            burn = cons.burning(dom.material, t_ign, t_now)
            src = _neighbours6(burn) & ~dom.solid()
            u_heat = lbm.velocity if local_grid is None else lbm.velocity + local_grid
            T = _advect_heat(T, u_heat, dt, h)
            T = prm.t_ambient + (T - prm.t_ambient) * np.exp(-prm.cooling * dt)
            T[src] = prm.t_flame
            # 6. particles
            hot = np.argwhere(burn & surface).astype(float)
            emitters = np.concatenate([front.pos, hot]) if len(front) else hot
            if emitters.shape[0]:
                nrm = fr.outward_normal(dfield.D, emitters, h)
                ev = np.clip(np.rint(emitters).astype(np.int64), 0, np.array(shape) - 1)
                fuel_e = dom.fuel[ev[:, 0], ev[:, 1], ev[:, 2]].astype(float)
                x = dom.to_world(emitters + 0.5 * nrm)
                pt.emit(parts, rng, x, nrm, fuel_e, wind_at(emitters), dt, prm.particle_rate,
                        prm.particle_lifetime, prm.particle_rise / mpu, prm.t_flame, 0.5 * h,
                        prm.max_particles)
            solid_now = dom.solid()

            def alive(x):
                idx = dom.to_index(x)
                inside = np.all((idx >= 0) & (idx <= np.array(shape) - 1), axis=1)
                v = np.clip(np.rint(idx).astype(np.int64), 0, np.array(shape) - 1)
                return inside & ~solid_now[v[:, 0], v[:, 1], v[:, 2]]

            pt.advance(parts, dt, lambda x: wind_at(dom.to_index(x)), prm.particle_drag_time,
                       alive)
        # per frame: distance field and solids follow the material
        changed = np.abs(dom.material - d_ref) > 0.02
        if np.any(changed):
            dfield = update_distance(dfield, dom.material, ISO, changed)
            d_ref = dom.material.copy()
            lbm.set_solid(dom.solid())
        res.max_wind = max(res.max_wind, float(np.abs(lbm.velocity).max(initial=0.0)))
        world_parts = _particles_in_world(parts, frame, t_end)
        _write_frame(sink, float(code), dom, front, world_parts, prm, h, frame, t_end)
        res.front_counts.append(len(front))
        res.particle_counts.append(len(parts))
        res.particle_frames.append(pt.snapshot(world_parts, t_end, float(code), prm.t_ambient,
                                               prm.t_flame))
    return res


def _particles_in_world(parts: pt.Particles, frame: FuelFrame, t: float) -> pt.Particles:
    """``parts`` (fuel frame, velocities relative to the fuel) as the world sees them at t."""
    if frame.motion is None:
        return parts
    x = parts.pos.reshape(-1, 3)
    return replace(parts, pos=frame.to_world(x, t),
                   vel=frame.vec_to_world(parts.vel.reshape(-1, 3), t) + frame.velocity(x, t))


def _write_frame(sink: OutputSink, code: float, dom: VoxelDomain, front: fr.FrontPoints,
                 parts: pt.Particles, prm: VoxelParams, h: float, frame: FuelFrame,
                 t: float) -> None:
    """One written frame; ``parts`` already in the world, the rest carried there by ``frame``."""
    vox = np.clip(np.rint(front.pos).astype(np.int64), 0, np.array(dom.shape) - 1) \
        if len(front) else np.zeros((0, 3), np.int64)
    fowner = dom.owner[vox[:, 0], vox[:, 1], vox[:, 2]] if len(front) else np.zeros(0, np.int16)
    for k, v in enumerate(dom.volumes):
        if v.combustible and v.fuel_density > 0:
            data = np.where(dom.owner == k, dom.material, 0.0) * (v.isovalue / ISO)
        else:
            data = dom.share[k] * (v.isovalue / ISO)
        sink.volume(burn_path(v.path, v.name), code, {"density": frame.place_grid(dom.grid(data), t)})
        if v.combustible:
            sel = fowner == k
            sink.points(front_points_path(v.path, v.name), code,
                        frame.to_world(dom.to_world(front.pos[sel]), t),
                        widths=0.5 * h)            # one constant width (guides)
    life_left = np.clip(1.0 - parts.age / np.maximum(parts.life, 1e-9), 0.0, 1.0)
    sink.points("Particles", code, parts.pos.copy(), widths=(1.0 + life_left) * h,
                primvars={"fire:age": parts.age.copy(),
                          "fire:temperature": parts.temperature(prm.t_ambient)},
                ids=parts.ids.copy(), velocities=parts.vel.copy())
