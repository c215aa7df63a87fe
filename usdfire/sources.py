"""Couples the fire to the smoke/heat solver: where and how much heat, smoke and
momentum the flames inject at time t.

Every particle of every live flame skeleton (from :mod:`usdfire.flames`) and
every voxel-fire flame particle (from :mod:`usdfire.voxel`) is an emitter.
Units: positions in stage units (world), heat in K · stage units³ / s, smoke in
density · stage units³ / s, velocity in stage units / s (what
:class:`usdfire.fluid.sources.Emitters` expects).

Flame skeletons:

* heat  = ``fire:fluid:heatRate`` (K/s) × the gas volume the particle stands for,
  V_p = π (0.15 l)² l / (n + 1) for a flame of length l with n + 1 particles
  (a flame is a thin column of hot gas ~0.3 l wide), so a flame heats the
  gas it occupies at heatRate whatever the grid resolution;
* smoke = ``fire:fluid:smokeRate`` (density/s) × V_p, likewise;
* velocity = the flame's local direction (skeleton tangent) × its rise speed
  (the flames' buoyancy), the momentum flames impose on the air.

Voxel-fire particles (``VoxelResult.particle_frames``, one frame per written
frame):

* each particle stands for one voxel of hot gas of the voxel-fire grid,
  V_p = h³ (h = ``VoxelResult.domain.h``, stage units; particles are drawn one
  to two voxels wide), weighted by how much of its birth excess temperature it
  still has: w = clamp((T − T_amb) / (T_flame − T_amb), 0, 1), with T the
  particle's temperature (K), T_flame its birth temperature and T_amb
  ``fire:fluid:ambientTemperature`` (K). So a particle emits heat
  heatRate × V_p × w and smoke smokeRate × V_p × w;
* velocity = the particle's own velocity (the LBM wind plus its rise), so the
  particles carry the gas along instead of braking it.

The solver samples the emitters at the start of every sub-step; between two
written frames the flames and particles of the earlier frame are held.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from usdfire.model import SimInputs

#: flame radius as a fraction of its length (the hot-gas column the flame stands for)
FLAME_RADIUS_FRACTION = 0.15


def _flame_emitters(frame, rise_speed: float, heat_rate: float, smoke_rate: float):
    pts = np.asarray(frame.points, dtype=np.float64)          # (N, n+1, 3)
    if pts.size == 0:
        return None
    n1 = pts.shape[1]
    lengths = np.asarray(frame.lengths, dtype=np.float64)
    vol = np.pi * (FLAME_RADIUS_FRACTION * lengths) ** 2 * lengths / n1   # (N,)
    tangent = np.gradient(pts, axis=1) if n1 > 1 else np.zeros_like(pts)
    norm = np.linalg.norm(tangent, axis=2, keepdims=True)
    tangent = np.divide(tangent, norm, out=np.zeros_like(tangent), where=norm > 0)
    per_point = np.repeat(vol, n1)
    return (pts.reshape(-1, 3), heat_rate * per_point, smoke_rate * per_point,
            (rise_speed * tangent).reshape(-1, 3))


def _particle_emitters(frame, ambient: float, heat_rate: float, smoke_rate: float,
                       volume: float):
    """Emitters of one voxel :class:`~usdfire.voxel.particles.ParticleFrame`.

    ``ambient`` K, ``heat_rate`` K/s, ``smoke_rate`` density/s, ``volume`` the gas
    volume one particle stands for, stage units³. None when the frame is empty.
    """
    pos = np.asarray(frame.positions, dtype=np.float64).reshape(-1, 3)
    if len(pos) == 0:
        return None
    temp = np.asarray(frame.temperatures, dtype=np.float64).reshape(-1)
    excess0 = float(frame.flame_temperature) - ambient
    if excess0 <= 0:                       # flames no hotter than the air: no heat
        return None
    w = np.clip((temp - ambient) / excess0, 0.0, 1.0)
    vel = np.asarray(frame.velocities, dtype=np.float64).reshape(-1, 3)
    return pos, heat_rate * volume * w, smoke_rate * volume * w, vel


def fire_emitters(inputs: SimInputs, surface_results, flames, voxel) -> Callable[[float], tuple]:
    """``emitters(t_seconds) -> (positions, heat, smoke, velocity)`` for the fluid solver.

    ``flames``: a :class:`usdfire.flames.pipeline` result (``frames``, ``buoyancy``)
    or None; ``voxel``: a :class:`usdfire.voxel.pipeline.VoxelResult` or None.
    At time t (s) each source uses its latest frame written at or before t; the
    voxel particles emit nothing before their first frame. Units as in the
    module docstring (stage units, seconds, Kelvin).
    """
    s = inputs.settings
    frames = list(flames.frames) if flames is not None else []
    times = np.array([f.seconds for f in frames])
    rise = float(flames.buoyancy) if flames is not None else 0.0
    vox_frames = list(getattr(voxel, "particle_frames", None) or [])
    vox_times = np.array([f.seconds for f in vox_frames])
    voxel_volume = 0.0                      # V_p of a voxel particle, stage units³
    if vox_frames:
        voxel_volume = float(voxel.domain.h) ** 3   # the grid the particles were simulated on

    def emitters(t: float):
        parts = []
        if len(frames):
            k = int(np.searchsorted(times, t + 1e-9, side="right")) - 1
            e = _flame_emitters(frames[max(k, 0)], rise, s.fluid_heat_rate, s.fluid_smoke_rate)
            if e is not None:
                parts.append(e)
        if len(vox_frames):
            k = int(np.searchsorted(vox_times, t + 1e-9, side="right")) - 1
            e = None
            if k >= 0:
                e = _particle_emitters(vox_frames[k], float(s.fluid_ambient_temperature),
                                       s.fluid_heat_rate, s.fluid_smoke_rate, voxel_volume)
            if e is not None:
                parts.append(e)
        if not parts:
            z = np.zeros((0, 3))
            return z, np.zeros(0), np.zeros(0), z
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(4))

    return emitters
