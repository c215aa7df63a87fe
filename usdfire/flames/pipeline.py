"""Flames over a simulation: planting, lifetimes, detachment, skeletons, output.

:func:`simulate` runs every surface fuel of ``inputs`` over ``inputs.clock``
and writes one ``<sim>/Flames`` BasisCurves sample per frame (docs/outputs.md):
one curve of n + 1 points per live flame, root first, ``widths`` tapering
from the root to 0 at the tip, uniform primvars ``fire:age`` (seconds since
birth), ``fire:detached`` (bool) and ``fire:id`` (int, stable over frames, in
birth order; handy for motion blur and for following one flame).

Two ways a fuel gets flames:

* **spreading fire** — ``surface_results[fuel.path].arrival_time`` exists and
  ``fire:spread:speed > 0``: flames are born on the burning region by the
  Poisson process of :mod:`usdfire.flames.planting` at
  ``fire:flames:density / fire:flames:lifetime`` per stage unit² per second
  (× local fuel density), so a steadily burning area A carries on average
  ``density·A`` live flames. Lifetime and peak length vary ±20% per flame; a
  flame's life is cut to the time its root has left to burn, so it reaches
  length 0 by the time the root burns out (no flame on burnt-out parts). Each
  flame detaches at ``fire:flames:detachRate`` per second; a detached base
  drifts s_0 ← s_0 + Δt·V(s_0, t) (forward Euler per sub-step) and the flame
  shrinks to 0 by its end of life.
* **candle** — no spread (``fire:spread:speed = 0``, or no surface result for
  the fuel): one flame per ``FireIgnition`` seed, rooted at the seed's surface
  point, born at ``fire:time``; it grows over the first half of
  ``fire:flames:lifetime``, burns at exactly ``fire:flames:peakLength`` (no
  random variation) and dies over the last half-lifetime, its whole life being
  ``fire:fuel:burnDuration``. Candle flames do not detach. Their flicker comes
  from the wind (a ``turbulence`` FireWind).

The flame wind is V = Σ b_i V_i + buoyancy·up (:func:`usdfire.fields.wind.flame_wind`);
the buoyant rise speed defaults to sqrt(|g|·peakLength) (Froude scaling).

Skeletons are built by the fused Dr.Jit kernel
:func:`usdfire.flames.kernels.skeletons_dr` (float64, equal to the numpy
reference :func:`usdfire.flames.skeleton.build_skeletons` to round-off);
detached bases drift in numpy (few points). Both stay out of the watertight
fuel meshes (:mod:`usdfire.flames.collide`, a signed distance grid built once
per run): flames on an underside creep round the object instead of rising
through it.

Moving fuels (``fuel.motion``): roots are (face, barycentric) points, so they
ride the posed surface; births are planted on the pose at the sub-step
(areas of the posed faces). A flame's skeleton follows the air **relative to
its moving root**, the streamline of V − u_root: that is where the particles
the root emitted over the last instants are, seen from the root, so a fuel
carried through still air trails its flames. Detached bases drift in world
space. Moving fuels are left out of the collider (it is one grid of the start
pose).

Time: sub-steps of at most min(1/fps, lifetime/8) seconds; the spread
population is pre-rolled from ``start − 1.2·lifetime`` so a fire already
burning at the first frame already carries its flames. Same seed (``fire:seed``)
→ identical output.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from usdfire.flames import collide as collidemod
from usdfire.fields import wind as windmod
from usdfire.flames import kernels, lifecycle, planting, skeleton
from usdfire.flames.params import FlamesParams
from usdfire.model import FuelMesh, OutputSink, SimInputs

#: output prim (relative to the simulation prim)
FLAMES_PATH = "Flames"
#: largest sub-step as a fraction of the flame lifetime
SUBSTEP_OF_LIFETIME = 1.0 / 8.0


@dataclass
class FlameFrame:
    """Every live flame at one written frame."""

    time_code: float
    seconds: float
    points: np.ndarray     #: (N, n+1, 3) skeleton particles, root first, stage units
    ages: np.ndarray       #: (N,) seconds since birth
    lengths: np.ndarray    #: (N,) skeleton arc length, stage units
    detached: np.ndarray   #: (N,) bool
    ids: np.ndarray        #: (N,) int64 stable flame id (birth order)
    fuel: np.ndarray       #: (N,) int64 index into ``inputs.fuels``
    lifetimes: np.ndarray  #: (N,) T of each flame's length curve, seconds
    plateaus: np.ndarray   #: (N,) P (held at the peak; candles), seconds; total life T + P
    peaks: np.ndarray      #: (N,) peak length, stage units


@dataclass
class FlamesResult:
    segments: int                     #: n (particles per skeleton = n + 1)
    buoyancy: float                   #: rise speed used, stage units/s
    frames: list[FlameFrame] = field(default_factory=list)


@dataclass
class Population:
    """Structure-of-arrays state of every flame born so far and not yet dead."""

    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    fuel: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    face: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    bary: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    birth: np.ndarray = field(default_factory=lambda: np.zeros(0))
    life: np.ndarray = field(default_factory=lambda: np.zeros(0))
    peak: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plateau: np.ndarray = field(default_factory=lambda: np.zeros(0))
    detach_age: np.ndarray = field(default_factory=lambda: np.zeros(0))
    base: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))   #: detached base
    free: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  #: base is drifting
    next_id: int = 0

    _FIELDS = ("ids", "fuel", "face", "bary", "birth", "life", "peak", "plateau",
               "detach_age", "base", "free")

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def add(self, fuel: int, roots: planting.Roots, life, peak, plateau, detach_age,
            base: np.ndarray) -> None:
        n = len(roots)
        if n == 0:
            return
        new = dict(ids=np.arange(self.next_id, self.next_id + n, dtype=np.int64),
                   fuel=np.full(n, fuel, np.int64), face=roots.face, bary=roots.bary,
                   birth=roots.birth, life=np.broadcast_to(life, n), peak=np.broadcast_to(peak, n),
                   plateau=np.broadcast_to(plateau, n), detach_age=np.broadcast_to(detach_age, n),
                   base=base, free=np.zeros(n, bool))
        for k in self._FIELDS:
            setattr(self, k, np.concatenate([getattr(self, k), np.asarray(new[k])]))
        self.next_id += n

    def keep(self, mask: np.ndarray) -> None:
        for k in self._FIELDS:
            setattr(self, k, getattr(self, k)[mask])

    @property
    def death(self) -> np.ndarray:
        return self.birth + self.life + self.plateau


def _split(inputs: SimInputs, params: FlamesParams,
           surface_results) -> tuple[list[tuple[int, FuelMesh, np.ndarray]],
                                         list[tuple[int, FuelMesh]]]:
    """Fuels with a spreading fire (index, fuel, arrival) and candle fuels (index, fuel)."""
    spread, candle = [], []
    for i, fuel in enumerate(inputs.fuels):
        res = None if surface_results is None else surface_results.get(fuel.path)
        if res is not None and params.spread_speed > 0:
            fuel = getattr(res, "fuel", fuel) or fuel
            lattice = getattr(res, "lattice", None)
            if lattice is not None and lattice.level > 1:
                spread.append((i, fuel, lattice))      # arrival inside the faces
                continue
            arrival = planting.extend_arrival(fuel, np.asarray(res.arrival_time, dtype=np.float64),
                                              float(inputs.clock.seconds[-1]),
                                              params.spread_speed)
            spread.append((i, fuel, arrival))
        else:
            candle.append((i, fuel))
    known = {f.path for f in inputs.fuels} | {v.path for v in inputs.volumes}
    for ig in inputs.ignitions:
        if ig.target not in known:
            raise ValueError(f"{ig.path}: fire:target = {ig.target!r} is not a fuel of the simulation")
    return spread, candle


def _plant_candles(pop: Population, inputs: SimInputs, s: FlamesParams, candle) -> None:
    for i, fuel in candle:
        roots, _ = planting.candle_roots(fuel, inputs.ignitions_of(fuel.path))
        life = min(s.lifetime, fuel.burn_duration)
        plateau = max(fuel.burn_duration - s.lifetime, 0.0)
        pop.add(i, roots, life, s.peak_length, plateau, np.inf,
                planting.surface_points(fuel, roots.face, roots.bary))


def _posed(fuel: FuelMesh, t: float) -> FuelMesh:
    """``fuel`` with its points posed at ``t`` seconds (itself when static)."""
    return fuel if fuel.motion is None else replace(fuel, points=fuel.points_at(t))


def _births(pop: Population, s: FlamesParams, spread, t0: float, t1: float,
            rng: np.random.Generator) -> None:
    rate = s.density / s.lifetime
    for i, fuel, arrival in spread:
        fuel = _posed(fuel, 0.5 * (t0 + t1))
        roots = planting.plant_births(fuel, arrival, t0, t1, rate, rng)
        n = len(roots)
        if n == 0:
            continue
        life, peak = lifecycle.vary(rng, n, s.lifetime, s.peak_length)
        remaining = (planting.arrival_at(arrival, fuel, roots.face, roots.bary)
                     + fuel.burn_duration - roots.birth)
        life = np.minimum(life, remaining)           # die (length 0) when the root burns out
        detach = lifecycle.detach_ages(rng, n, s.detach_rate)
        pop.add(i, roots, life, peak, 0.0, detach,
                planting.surface_points(fuel, roots.face, roots.bary))


def _root_positions(pop: Population, fuels: list[FuelMesh], t: float) -> np.ndarray:
    """(N, 3) roots on the surfaces posed at ``t`` seconds."""
    out = np.empty((len(pop), 3))
    for i in np.unique(pop.fuel):
        m = pop.fuel == i
        out[m] = planting.surface_points(_posed(fuels[i], t), pop.face[m], pop.bary[m])
    return out


def _root_velocities(pop: Population, fuels: list[FuelMesh], t: float) -> np.ndarray | None:
    """(N, 3) velocities of the roots at ``t`` (stage units/s); None when no fuel moves."""
    if all(fuels[i].motion is None for i in np.unique(pop.fuel)):
        return None
    out = np.zeros((len(pop), 3))
    for i in np.unique(pop.fuel):
        if fuels[i].motion is not None:
            m = pop.fuel == i
            u = fuels[i].velocity_at(t)[fuels[i].faces[pop.face[m]]]
            out[m] = np.einsum("nk,nkd->nd", pop.bary[m], u)
    return out


def _advance(pop: Population, inputs: SimInputs, fuels, wind, t: float, t1: float,
             collider=None) -> None:
    """Move detached bases over (t, t1] (kept out of the fuel by ``collider``) and drop
    the flames dead by t1."""
    if len(pop):
        t_det = pop.birth + pop.detach_age
        going = (t_det <= t1) & (t_det < pop.death)
        new = going & ~pop.free
        if np.any(new):                    # leave the root at the detach time
            pop.base[new] = _root_positions(pop, fuels, t1)[new]
            pop.free[new] = True
        if np.any(going):
            dt = t1 - np.maximum(t, t_det[going])
            moved = skeleton.drift(pop.base[going], wind, t, dt)
            pop.base[going] = collider.push_out(moved) if collider is not None else moved
    pop.keep(pop.death > t1)


def _frame(pop: Population, inputs: SimInputs, fuels, buoyancy: float, t: float, code: float,
           n: int, up: np.ndarray, collider=None) -> FlameFrame:
    age = t - pop.birth
    live = (age >= 0.0) & (age < pop.life + pop.plateau)
    idx = np.flatnonzero(live)
    age = age[idx]
    lengths = lifecycle.flame_length(age, pop.life[idx], pop.peak[idx], pop.plateau[idx],
                                     pop.detach_age[idx])
    detached = age > pop.detach_age[idx]
    roots = _root_positions(pop, fuels, t)[idx] if idx.size else np.zeros((0, 3))
    roots[detached] = pop.base[idx][detached]
    vel = _root_velocities(pop, fuels, t) if idx.size else None
    if vel is not None:               # moving roots: the streamline of the air relative to each root
        rel = vel[idx]
        rel[detached] = 0.0

        def wind(x, tt):
            return windmod.flame_wind(inputs, x, tt, buoyancy) - rel
        pts = skeleton.build_skeletons(roots, lengths, n, wind, t, up, collider)
    else:
        pts = kernels.skeletons_dr(inputs, roots, lengths, n, t, buoyancy, up, collider)
    return FlameFrame(float(code), float(t), pts, age, lengths, detached,
                      pop.ids[idx].copy(), pop.fuel[idx].copy(), pop.life[idx].copy(),
                      pop.plateau[idx].copy(), pop.peak[idx].copy())


def write_frame(sink: OutputSink, frame: FlameFrame, segments: int) -> None:
    """One ``<sim>/Flames`` time sample (an empty sample when no flame lives)."""
    n_f = frame.points.shape[0]
    sink.curves(FLAMES_PATH, frame.time_code, frame.points.reshape(-1, 3),
                np.full(n_f, segments + 1, dtype=np.int32), wrap="nonperiodic",
                widths=skeleton.taper_widths(frame.lengths, segments),
                uniform_primvars={"fire:age": frame.ages.astype(np.float64),
                                  "fire:detached": frame.detached.astype(bool),
                                  "fire:id": frame.ids.astype(np.int64)})


def simulate(inputs: SimInputs, params: FlamesParams, sink: OutputSink,
             surface_results: dict[str, object] | None = None, collide: bool = True) -> FlamesResult:
    """Run the flames over ``inputs.clock`` and write ``<sim>/Flames`` each frame.

    ``params``: the checked ``fire:flames:*`` settings
    (:func:`usdfire.solver_params.flames_params`); ``params.buoyancy`` > 0
    overrides the rise speed (stage units/s).
    ``surface_results`` maps a fuel path to an object with ``arrival_time``
    ((V,) seconds, inf = never) and optionally ``fuel``; None = no spread
    (candles only).
    ``collide``: keep skeleton particles and drifting bases out of the
    watertight fuel meshes (:mod:`usdfire.flames.collide`).
    """
    s = params
    n = int(s.segments)
    if not s.enabled:
        return FlamesResult(n, 0.0)
    up = windmod.up_direction(inputs.gravity)
    b = windmod.default_buoyancy(inputs.gravity, s.peak_length) if not s.buoyancy \
        else float(s.buoyancy)
    result = FlamesResult(n, b)

    def wind(x, t):
        return windmod.flame_wind(inputs, x, t, b)

    spread, candle = _split(inputs, s, surface_results)
    fuels = list(inputs.fuels)
    for i, fuel, _ in spread:
        fuels[i] = fuel
    collider = collidemod.build_collider([f for f in fuels if f.motion is None]) if collide else None
    rng = np.random.default_rng([int(s.seed) & 0xFFFFFFFF, 0x666C616D])   # "flam"
    pop = Population()
    _plant_candles(pop, inputs, s, candle)

    clock = inputs.clock
    secs = clock.seconds
    dt_max = min(1.0 / clock.fps, SUBSTEP_OF_LIFETIME * s.lifetime)
    t = float(secs[0]) - ((1.0 + lifecycle.VARIATION) * s.lifetime if spread else 0.0)
    for code, t_f in zip(clock.codes, secs):
        span = float(t_f) - t
        steps = int(np.ceil(span / dt_max - 1e-9)) if span > 0 else 0
        for k in range(steps):
            t1 = t + span * (k + 1) / steps if k < steps - 1 else float(t_f)
            t0 = t + span * k / steps
            _births(pop, s, spread, t0, t1, rng)
            _advance(pop, inputs, fuels, wind, t0, t1, collider)
        t = float(t_f)
        frame = _frame(pop, inputs, fuels, b, t, code, n, up, collider)
        result.frames.append(frame)
        write_frame(sink, frame, n)
    return result
