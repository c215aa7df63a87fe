"""The flames solver's parameters: the ``fire:flames:*`` settings, units converted.

Plain frozen data. :func:`usdfire.solver_params.flames_params` builds it from
the ``FireSimulation`` settings and checks every value against
:mod:`usdfire.ranges` once; :func:`usdfire.flames.pipeline.simulate` takes it
as given.
"""
from __future__ import annotations

from dataclasses import dataclass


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
