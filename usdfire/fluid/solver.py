"""The stable-fluids driver: owns the MAC buffers and runs one step as a list of kernels.

State (flat Dr.Jit ``Float`` arrays, layout in :mod:`usdfire.fluid.grid`):
``u = (ux, uy, uz)`` face velocities (stage units / s), ``density`` (smoke,
arbitrary units ≥ 0), ``temperature`` (K, ambient 293.15 K), ``q`` (the last
pressure-like potential, stage units² / s, warm-starts the next solve).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdfire.backend import Float, dr, from_numpy
from usdfire.fluid import advect as adv
from usdfire.fluid import diffuse as dif
from usdfire.fluid import forces as frc
from usdfire.fluid import project as prj
from usdfire.fluid import sources as src
from usdfire.fluid.grid import FluidGrid
from usdfire.model import AMBIENT_K


#: smallest normal float32
_FLT_MIN = 1.1754943508222875e-38
#: smoke density below which a cell holds no smoke (zeroed after every step)
SMOKE_FLOOR = 1e-20


@dataclass(frozen=True)
class FluidParams:
    """Solver parameters (units: stage units, seconds, Kelvin).

    :meth:`usdfire.fluid.params.FluidRunParams.from_settings` fills viscosity, buoyancy,
    cooling, ambient and gravity from the ``FireSimulation`` settings.
    """

    viscosity: float = 0.0          #: ν, stage units² / s, >= 0
    buoyancy: float = 1.0           #: β, stage units / s² per K above ambient, >= 0
    cooling: float = 1.0            #: c, 1 / s, >= 0
    smoke_weight: float = 0.0       #: α, stage units / s² per unit smoke density (sinks smoke)
    smoke_dissipation: float = 0.0  #: 1 / s, exponential smoke decay (0 = conserved)
    ambient: float = AMBIENT_K      #: K, > 0
    gravity: tuple = (0.0, -9.81, 0.0)  #: only its direction is used (buoyancy acts along −g)
    scheme: str = "maccormack"      #: or "semi-lagrangian" (Stam's original, cheaper, more dissipative)
    trace: str = "rk2"              #: or "euler" (first-order backtrace, cheaper)
    pressure_tol: float = 1e-5      #: relative residual of the Poisson solve
    pressure_max_iter: int | None = None  #: None: 100 with the multigrid preconditioner, 2000 without
    pressure_multigrid: bool = True  #: precondition the pressure CG by a multigrid V-cycle (False: plain CG)
    diffuse_tol: float = 1e-6
    source_relax_time: float = 0.05  #: τ, s: how fast emitter velocity is imposed

    def validate(self, where: str = "fluid") -> None:
        """The tunables that are not settings (the settings' ranges are checked when the
        stage is read, or by :func:`usdfire.solver_params.check`)."""
        for name in ("smoke_dissipation", "source_relax_time"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{where}: {name} = {v!r} must be finite and >= 0")
        if self.scheme not in adv.SCHEMES:
            raise ValueError(f"{where}: advection scheme {self.scheme!r} not in {adv.SCHEMES}")
        if self.trace not in adv.TRACES:
            raise ValueError(f"{where}: trace {self.trace!r} not in {adv.TRACES}")

    @property
    def up(self) -> np.ndarray:
        gv = np.asarray(self.gravity, dtype=np.float64)
        n = np.linalg.norm(gv)
        return -gv / n if n > 0 else np.zeros(3)


@dataclass
class StepStats:
    dt: float
    pressure_iterations: int = 0
    pressure_residual: float = 0.0
    extra: dict = field(default_factory=dict)


class FluidSolver:
    """Stam's stable fluids on a MAC grid, with smoke density and temperature."""

    def __init__(self, grid: FluidGrid, params: FluidParams | None = None):
        self.grid = grid
        self.params = params or FluidParams()
        self.params.validate()
        n = grid.n
        self.u = tuple(dr.zeros(Float, n) for _ in range(3))
        self.density = dr.zeros(Float, n)
        self.temperature = dr.full(Float, self.params.ambient, n)
        self.q = dr.zeros(Float, n)
        self.time = 0.0

    # -- state in and out (numpy, (nx, ny, nz)) ---------------------------------
    def set_velocity(self, ux: np.ndarray, uy: np.ndarray, uz: np.ndarray) -> None:
        """Set the face velocities from (nx, ny, nz) arrays (see grid.py for positions)."""
        from usdfire.fluid import stencil as st
        self.u = tuple(st.zero_walls(self.grid, from_numpy(Float, a), c)
                       for c, a in enumerate((ux, uy, uz)))
        dr.eval(*self.u)

    def set_scalars(self, density: np.ndarray | None = None, temperature: np.ndarray | None = None) -> None:
        if density is not None:
            self.density = from_numpy(Float, density)
        if temperature is not None:
            self.temperature = from_numpy(Float, temperature)

    def face_velocity(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = self.grid.shape
        return tuple(np.array(v).reshape(s) for v in self.u)  # type: ignore[return-value]

    def cell_velocity(self) -> np.ndarray:
        """(nx, ny, nz, 3) velocity at cell centres (mean of opposite faces)."""
        from usdfire.fluid import stencil as st
        v = st.velocity_on_lattice(self.grid, self.u, None)
        dr.eval(v)
        return np.stack([np.array(v[c]).reshape(self.grid.shape) for c in range(3)], axis=-1)

    def density_array(self) -> np.ndarray:
        return np.array(self.density).reshape(self.grid.shape)

    def temperature_array(self) -> np.ndarray:
        return np.array(self.temperature).reshape(self.grid.shape)

    def max_speed(self) -> float:
        return float(max(dr.max(dr.abs(v))[0] for v in self.u))

    # -- sources --------------------------------------------------------------
    def _inject(self, dt: float, e: src.Emitters) -> None:
        """Heat, smoke and momentum from the emitters over ``dt`` (3 + 6 scatter kernels)."""
        g, p = self.grid, self.params
        X = src.to_grid_units(g, e.positions)
        inv_vol = 1.0 / g.h ** 3
        heat, smoke = src.splat(g, X, [from_numpy(Float, e.heat),
                                       from_numpy(Float, e.smoke)], None)
        self.temperature = self.temperature + (dt * inv_vol) * heat
        self.density = self.density + (dt * inv_vol) * smoke
        dr.eval(self.temperature, self.density)
        ones = dr.full(Float, 1.0, e.count)
        target, cover = [], []
        for c in range(3):
            w, wv = src.splat(g, X, [ones, from_numpy(Float, e.velocity[:, c])], c)
            cover.append(w)
            target.append(dr.select(w > 0, wv / dr.maximum(w, 1e-30), 0.0))
        self.u = frc.relax_velocity(g, self.u, tuple(target), tuple(cover), p.source_relax_time, dt)

    def _flush_subnormals(self) -> None:
        """Set the vanishing tail of the state to 0: smoke density below
        :data:`SMOKE_FLOOR`, and subnormal temperature and velocity values.

        The decaying edge of a plume reaches densities of 1e-35 and below, where
        float32 arithmetic runs through subnormals; there the results were seen
        to differ in their low digits between Dr.Jit thread counts (1e-5
        relative at 1e-35, 38 of 90k cells after 16 frames of the smoke
        example), which then changed the written VDBs. Such densities are no
        smoke at all; zeroing them makes a step the same on any number of
        threads. Fused into the step's kernels (no extra pass).
        """
        self.density = dr.select(dr.abs(self.density) < SMOKE_FLOOR, 0.0, self.density)
        self.temperature = dr.select(dr.abs(self.temperature) < _FLT_MIN, 0.0, self.temperature)
        self.u = tuple(dr.select(dr.abs(c) < _FLT_MIN, 0.0, c) for c in self.u)

    # -- one step -------------------------------------------------------------
    def step(self, dt: float, sources: src.Emitters | None = None) -> StepStats:
        """Advance by ``dt`` seconds (any dt >= 0): Stam's four steps plus the scalars."""
        if not (np.isfinite(dt) and dt >= 0):
            raise ValueError(f"fluid step: dt = {dt!r} must be finite and >= 0")
        g, p = self.grid, self.params
        stats = StepStats(dt=dt)
        if dt == 0.0:
            return stats
        # 0. sources: splat heat, smoke (cells) and emitter velocity (faces)
        if sources is not None and sources.count:
            self._inject(dt, sources)
        # 1. add force: buoyancy from temperature (and smoke weight) along −gravity
        f = frc.buoyancy_force(g, self.temperature, self.density, p.up, p.buoyancy,
                               p.smoke_weight, p.ambient)
        u1 = frc.add_force(g, self.u, f, dt)
        # 2. advect: self-advection of the velocity (traced in u1)
        u2 = adv.advect_velocity(g, u1, dt, p.scheme, p.trace)
        # 3. diffuse: implicit viscosity (I − ν dt ∇²) u3 = u2 (skipped when ν = 0)
        u3 = dif.diffuse_velocity(g, u2, p.viscosity, dt, tol=p.diffuse_tol)
        # 4. project: ∇²q = ∇·u3, u4 = u3 − ∇q
        u4, self.q, ps = prj.project(g, u3, self.q, tol=p.pressure_tol, max_iter=p.pressure_max_iter,
                                     multigrid=p.pressure_multigrid)
        stats.pressure_iterations, stats.pressure_residual = ps.iterations, ps.residual
        # 5. scalars: advect smoke and temperature in the divergence-free u4
        self.density = adv.advect_scalar(g, self.density, u4, dt, p.scheme, p.trace)
        self.temperature = adv.advect_scalar(g, self.temperature, u4, dt, p.scheme, p.trace)
        # 6. cooling toward ambient (exact exponential) and optional smoke dissipation
        self.temperature = frc.cool(self.temperature, p.cooling, dt, p.ambient)
        self.density = frc.decay(self.density, p.smoke_dissipation, dt)
        self.u = u4
        self._flush_subnormals()
        self.time += dt
        return stats
