"""Nonuniform front speed: only the magnitude of a front vertex's velocity
(shared by the surface fronts and the voxel fronts).

The direction of a front vertex is always the outward normal of the front in the
surface (unit tangent ``n``); this module gives its speed |v| (stage units/s):

    s = s0 * F * exp( clamp( k_w * (w . n) / U_ref  +  k_s * (n . up), -8, 8 ) )
    F = rho * O            (0 if the fuel is not combustible)

* ``s0``   -- ``fire:spread:speed`` (base speed on flat, level fuel with rho = O = 1),
  stage units / s (converted from m/s);
* ``rho``  -- fuel density ``primvars:fire:fuelDensity`` (>= 0) and ``O`` the oxygen
  factor ``primvars:fire:oxygen`` (>= 0); F = rho * O is formed at the mesh vertices
  and interpolated barycentrically at the front vertex
  (:func:`usdfire.surface.topology.fuel_term_at`); rho = 0 stops the front there;
* ``w``    -- the user wind V(x, t) at the vertex (stage units / s), ``w . n`` its
  component along the outward front normal in the surface; ``U_ref`` = 1 m/s in
  stage units (so the factor is e^{k_w} at a 1 m/s tail wind, e^{-k_w} head wind);
  ``k_w`` = ``fire:spread:windFactor`` (>= 0);
* ``up``   -- the unit vector against gravity; ``n . up`` = sine of the climb angle
  of the spread direction (+1 straight up a wall, -1 straight down, 0 on level
  ground or along a contour); ``k_s`` = ``fire:spread:slopeFactor`` (>= 0);
* the exponent is clamped to [-8, 8] so the factor stays in [3.4e-4, 2981].

The factor is positive, so the speed is never negative (the front never
shrinks); it is exactly ``s0 * rho * O`` with no wind on level ground.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from usdfire.fields.wind import user_wind

EXPONENT_CLAMP = 8.0


@dataclass(frozen=True)
class SpreadParams:
    """The ``fire:spread:*`` settings of the speed formula, units converted.

    Part of the surface fronts' and the voxel fronts' params
    (:class:`usdfire.surface.params.SurfaceParams`,
    :class:`usdfire.voxel.params.VoxelParams`), built from checked settings.
    """

    speed: float = 0.05          #: s0, stage units / s, >= 0
    wind_factor: float = 1.0     #: k_w, dimensionless, >= 0
    slope_factor: float = 1.0    #: k_s, dimensionless, >= 0

    @classmethod
    def from_settings(cls, settings) -> "SpreadParams":
        """``fire:spread:*`` of checked :class:`usdfire.model.Settings` (speed in stage units/s)."""
        return cls(speed=float(settings.spread_speed), wind_factor=float(settings.spread_wind_factor),
                   slope_factor=float(settings.spread_slope_factor))


@dataclass
class SpeedModel:
    """Parameters of the speed formula (see module docstring)."""

    base: float                  #: s0, stage units / s, >= 0
    wind_factor: float = 1.0     #: k_w, >= 0
    slope_factor: float = 1.0    #: k_s, >= 0
    up: np.ndarray | None = None  #: unit vector against gravity (None: no slope term)
    wind_ref: float = 1.0        #: U_ref = 1 m/s in stage units / s
    wind: Callable[[np.ndarray, float], np.ndarray] | None = None  #: V(x, t), arrays in/out

    @classmethod
    def from_params(cls, spread: SpreadParams, inputs) -> "SpeedModel":
        """Build from checked ``spread`` params and :class:`usdfire.model.SimInputs`
        (gravity, metres per unit, wind bases)."""
        g = np.asarray(inputs.gravity, dtype=np.float64)
        gn = float(np.linalg.norm(g))
        up = -g / gn if gn > 0 else None
        mpu = float(inputs.stage.meters_per_unit)
        return cls(base=float(spread.speed), wind_factor=float(spread.wind_factor),
                   slope_factor=float(spread.slope_factor), up=up, wind_ref=1.0 / mpu,
                   wind=_wind_of(inputs.winds) if inputs.winds else None)

    def factor(self, x: np.ndarray, n: np.ndarray, t: float,
               surface_velocity: np.ndarray | None = None) -> np.ndarray:
        """The wind-and-slope factor exp(...) (N,) at positions x with outward normals n.

        ``surface_velocity`` (N, 3) stage units/s: the fuel's own motion at x; the
        wind term then uses the air relative to the surface, w - u (a torch carried
        through still air meets a head wind)."""
        expo = np.zeros(x.shape[0])
        if self.wind_factor > 0 and (self.wind is not None or surface_velocity is not None):
            w = np.asarray(self.wind(x, t), dtype=np.float64) if self.wind is not None \
                else np.zeros_like(x)
            if surface_velocity is not None:
                w = w - surface_velocity
            expo += self.wind_factor * np.sum(w * n, axis=1) / self.wind_ref
        if self.up is not None and self.slope_factor > 0:
            expo += self.slope_factor * (n @ self.up)
        return np.exp(np.clip(expo, -EXPONENT_CLAMP, EXPONENT_CLAMP))

    def speed(self, fuel_term: np.ndarray, x: np.ndarray, n: np.ndarray, t: float,
              surface_velocity: np.ndarray | None = None) -> np.ndarray:
        """s (N,) stage units / s from the fuel term F = rho * O (N,), positions and normals
        (and the surface's own velocity, see :meth:`factor`)."""
        return self.base * np.maximum(fuel_term, 0.0) * self.factor(x, n, t, surface_velocity)


def _wind_of(winds) -> Callable[[np.ndarray, float], np.ndarray]:
    """V(x, t) of a fixed list of wind bases, as the callable :class:`SpeedModel` takes."""
    winds = tuple(winds)
    return lambda x, t: user_wind(winds, x, t)
