"""The flames solver's parameters: the ``fire:flames:*`` settings, units converted.

Plain frozen data, built by :meth:`FlamesParams.from_settings`;
:func:`usdfire.flames.pipeline.simulate` takes it as given (the settings were
range-checked when the stage was read, or by :func:`usdfire.solver_params.check`
for inputs built without a stage).
"""
from __future__ import annotations

from dataclasses import dataclass

from usdfire.model import Settings


@dataclass(frozen=True)
class FlamesParams:
    """What :func:`usdfire.flames.pipeline.simulate` reads besides the stage inputs."""

    enabled: bool = True          #: ``fire:flames:enabled``
    density: float = 200.0        #: flames per stage unit² of burning area, >= 0
    segments: int = 8             #: skeleton segments per flame, in [1, 64]
    lifetime: float = 1.0         #: seconds, > 0
    peak_length: float = 0.2      #: stage units, > 0
    detach_rate: float = 0.1      #: 1 / s, >= 0
    buoyancy: float = 0.0         #: rise speed, stage units / s, >= 0; 0 = sqrt(|g| * peak_length)
    seed: int = 0                 #: ``fire:seed``
    spread_speed: float = 0.05    #: ``fire:spread:speed``, stage units / s; 0 = candles only

    @classmethod
    def from_settings(cls, settings: Settings) -> "FlamesParams":
        """``fire:flames:*``, ``fire:seed`` and the spread speed of checked settings."""
        s = settings
        return cls(enabled=bool(s.flames_enabled), density=s.flames_density,
                   segments=int(s.flames_segments), lifetime=s.flames_lifetime,
                   peak_length=s.flames_peak_length, detach_rate=s.flames_detach_rate,
                   buoyancy=s.flames_buoyancy, seed=s.seed, spread_speed=s.spread_speed)
