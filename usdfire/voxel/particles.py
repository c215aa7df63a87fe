"""Flame particles: emitted from the fire, carried by the LBM wind, cooling with age.

* emission (Zhao et al. 2003, §5): from the front points and the burning
  surface voxels, ``rate`` particles per second per emitter, with initial
  velocity = local wind + ``rise`` · fuel along the outward surface normal
  (stage units/s);
* lifespan = ``lifetime`` · clamp(fuel, 0.25, 4) · U(0.75, 1.25) seconds (the
  fuel term of the emitter sets how long its flames live);
* advection: the velocity relaxes to the wind w(x) with time constant
  ``drag_time`` (s): v ← w + (v − w) e^{−dt/τ}, x ← x + v dt;
* temperature (K): T = T_amb + (T₀ − T_amb) e^{−3 age / life}, i.e. 5% of the
  excess left at the end of life;
* particles die at the end of life, outside the domain or inside material.
Random choices use one numpy Generator seeded from ``fire:seed``.

Once per written frame the pipeline keeps a :class:`ParticleFrame` (float32
copies of positions, velocities and temperatures), which
:func:`usdfire.sources.fire_emitters` turns into heat/smoke emitters for the
fluid solver.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Particles:
    pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))    #: world, stage units
    vel: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))    #: stage units / s
    age: np.ndarray = field(default_factory=lambda: np.zeros(0))         #: s
    life: np.ndarray = field(default_factory=lambda: np.zeros(0))        #: s
    t0: np.ndarray = field(default_factory=lambda: np.zeros(0))          #: K at birth
    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  #: unique per particle, in birth order
    next_id: int = 0                                                     #: the id the next particle gets

    def __len__(self) -> int:
        return int(self.age.shape[0])

    def keep(self, m: np.ndarray) -> None:
        self.pos, self.vel, self.age, self.life, self.t0, self.ids = (
            self.pos[m], self.vel[m], self.age[m], self.life[m], self.t0[m], self.ids[m])

    def temperature(self, t_amb: float) -> np.ndarray:
        return t_amb + (self.t0 - t_amb) * np.exp(-3.0 * self.age / np.maximum(self.life, 1e-9))


@dataclass(frozen=True)
class ParticleFrame:
    """The flame particles of one written frame, as the fluid coupling reads them.

    Arrays are read-only float32 copies (not views of the live particle state).
    """

    seconds: float              #: time of the frame, s
    time_code: float            #: the frame's time code
    positions: np.ndarray       #: (N, 3) world, stage units
    velocities: np.ndarray      #: (N, 3) stage units / s
    temperatures: np.ndarray    #: (N,) K
    flame_temperature: float    #: K, the particles' temperature at birth
    ambient_temperature: float  #: K, what the particles cool toward

    def __len__(self) -> int:
        return int(self.temperatures.shape[0])


def snapshot(p: Particles, seconds: float, time_code: float, t_amb: float,
             t_flame: float) -> ParticleFrame:
    """A :class:`ParticleFrame` of ``p`` now (float32 copies, read-only)."""
    def frozen(a):
        a = np.array(a, dtype=np.float32)     # always a copy
        a.setflags(write=False)
        return a

    return ParticleFrame(seconds=float(seconds), time_code=float(time_code),
                         positions=frozen(p.pos.reshape(-1, 3)),
                         velocities=frozen(p.vel.reshape(-1, 3)),
                         temperatures=frozen(p.temperature(t_amb)),
                         flame_temperature=float(t_flame), ambient_temperature=float(t_amb))


def emit(p: Particles, rng: np.random.Generator, x: np.ndarray, normal: np.ndarray,
         fuel: np.ndarray, wind: np.ndarray, dt: float, rate: float, lifetime: float,
         rise: float, t_flame: float, jitter: float, max_count: int) -> int:
    """Add Poisson(rate·dt) particles per emitter at x (N,3) with outward normals (N,3)."""
    if x.shape[0] == 0 or rate <= 0:
        return 0
    k = rng.poisson(rate * dt, size=x.shape[0])
    if k.sum() == 0:
        return 0
    rep = np.repeat(np.arange(x.shape[0]), k)
    m = rep.shape[0]
    f = np.clip(fuel[rep], 0.25, 4.0)
    pos = x[rep] + jitter * rng.uniform(-1, 1, (m, 3))
    vel = wind[rep] + (rise * f)[:, None] * normal[rep]
    life = lifetime * f * rng.uniform(0.75, 1.25, m)
    p.pos = np.concatenate([p.pos, pos])
    p.vel = np.concatenate([p.vel, vel])
    p.age = np.concatenate([p.age, np.zeros(m)])
    p.life = np.concatenate([p.life, life])
    p.t0 = np.concatenate([p.t0, np.full(m, t_flame)])
    p.ids = np.concatenate([p.ids, np.arange(p.next_id, p.next_id + m, dtype=np.int64)])
    p.next_id += m
    if len(p) > max_count:                       # drop the oldest
        p.keep(np.argsort(p.age)[:max_count])
    return m


def advance(p: Particles, dt: float, wind_fn, drag_time: float, alive_fn) -> None:
    """Age, relax to the wind, move, and remove dead particles.

    wind_fn(x) -> (N,3) stage units/s; alive_fn(x) -> (N,) bool (inside the
    domain and not inside material).
    """
    if len(p) == 0:
        return
    w = wind_fn(p.pos)
    a = np.exp(-dt / max(drag_time, 1e-9))
    p.vel = w + (p.vel - w) * a
    p.pos = p.pos + p.vel * dt
    p.age = p.age + dt
    p.keep((p.age < p.life) & alive_fn(p.pos))
