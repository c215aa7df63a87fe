"""LBM wind around the voxel object, in stage units: unit conversion and coupling.

The lattice spacing is the voxel size h (stage units) and the lattice step
dt_lb = u_lat_max · h / U (s), U the largest expected speed (user wind or the
buoyant scale), so every velocity stays ≤ u_lat_max (0.1) lattice units:
u_stage = u_lat · h / dt_lb. The relaxation time τ (default 0.6) sets an
effective, LES-like viscosity ν = (τ − ½)/3 · h²/dt_lb (stage units²/s), far
above air's at these resolutions — the price of a coarse, stable lattice.

Boundary faces follow the user wind u∞ (the uniform ``FireWind`` prims at the
simulation start): faces it blows in through are velocity inlets at u∞, the
faces it leaves through and the top face (against gravity) are outflows, faces
parallel to it are far-field inlets at u∞. Buoyancy: Boussinesq, the force per
unit mass −g · β (T − T_amb)/T_amb in lattice units g·dt_lb²/h.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates

from usdfire.voxel.lbm import FACES, Lattice, LatticeConfig


def face_modes(u_inf: np.ndarray, up: np.ndarray) -> dict[str, str]:
    """Face -> LBM mode for a free-stream velocity u∞ and the up vector."""
    modes = {}
    for f in FACES:
        a = "xyz".index(f[1])
        nrm = np.zeros(3)
        nrm[a] = 1.0 if f[0] == "+" else -1.0
        un = float(u_inf @ nrm)
        if nrm @ up > 0.5 or un > 1e-12:
            modes[f] = "outflow"
        else:
            modes[f] = "inlet"
    return modes


class LBMWind:
    """Owns the lattice; advances it in seconds and reads velocities in stage units/s."""

    def __init__(self, shape, h: float, solid: np.ndarray, u_inf: np.ndarray, gravity: np.ndarray,
                 speed_scale: float, tau: float = 0.6, u_lat_max: float = 0.1,
                 buoyancy: float = 1.0) -> None:
        if not speed_scale > 0:
            raise ValueError(f"LBM wind speed scale must be > 0, got {speed_scale}")
        self.h = float(h)
        self.dt_lb = u_lat_max * self.h / float(speed_scale)
        g = np.asarray(gravity, float)
        gn = np.linalg.norm(g)
        up = -g / gn if gn > 0 else np.array([0.0, 0.0, 1.0])
        self.u_inf = np.asarray(u_inf, float)
        self.cfg = LatticeConfig(tuple(shape), tau=tau, faces=face_modes(self.u_inf, up),
                                 forcing=buoyancy > 0)
        self.lattice = Lattice(self.cfg, solid=solid)
        self.set_free_stream(self.u_inf)
        if buoyancy > 0:
            self.lattice.force_vector = -g * buoyancy * self.dt_lb ** 2 / self.h
            self.lattice.set_force_scale(np.zeros(shape, np.float32))
        self._u = np.zeros(tuple(shape) + (3,))
        self._carry = 0.0

    @property
    def nu(self) -> float:
        """Effective kinematic viscosity, stage units² / s."""
        return self.cfg.nu * self.h ** 2 / self.dt_lb

    def set_free_stream(self, u_inf: np.ndarray) -> None:
        self.lattice.inlet_velocity = np.asarray(u_inf, float) * self.dt_lb / self.h

    def set_solid(self, solid: np.ndarray) -> None:
        self.lattice.set_solid(solid)

    def set_heat(self, excess: np.ndarray) -> None:
        """(T − T_amb)/T_amb per cell (0 in solids)."""
        if self.cfg.forcing:
            self.lattice.set_force_scale(excess)

    def advance(self, seconds: float) -> int:
        """Run the lattice for ``seconds`` (carrying fractional steps); returns steps run."""
        self._carry += seconds / self.dt_lb
        n = int(np.floor(self._carry))
        self._carry -= n
        if n:
            self.lattice.step(n)
            _, u = self.lattice.macroscopic()
            self._u = u * (self.h / self.dt_lb)
        return n

    @property
    def velocity(self) -> np.ndarray:
        """(nx,ny,nz,3) stage units/s at voxel centres (0 inside solids)."""
        return self._u

    def sample(self, idx: np.ndarray) -> np.ndarray:
        """Trilinear wind (N,3) stage units/s at fractional voxel indices (N,3)."""
        if idx.shape[0] == 0:
            return np.zeros((0, 3))
        return np.stack([map_coordinates(self._u[..., a], idx.T, order=1, mode="nearest")
                         for a in range(3)], axis=1)
