"""The stable-fluids solver's parameters (:class:`FluidRunParams`), built from the settings.

Its parts are the solver's coefficients (:class:`usdfire.fluid.solver.FluidParams`)
and the grid it asks for (:class:`usdfire.fluid.grid.GridSpec`).
:func:`usdfire.fluid.pipeline.simulate` takes it as given (the settings were
range-checked when the stage was read, or by :func:`usdfire.solver_params.check`).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from usdfire.fluid.grid import GridSpec
from usdfire.fluid.solver import FluidParams
from usdfire.model import Settings


@dataclass(frozen=True)
class FluidRunParams:
    """What :func:`usdfire.fluid.pipeline.simulate` reads besides the stage inputs,
    built by :meth:`from_settings` from the ``fire:fluid:*`` settings."""

    physics: FluidParams = field(default_factory=FluidParams)  #: the solver's coefficients
    grid: GridSpec = field(default_factory=GridSpec)           #: resolution, boundary, domain
    enabled: bool = True                                       #: ``fire:fluid:enabled``

    @classmethod
    def from_settings(cls, settings: Settings, gravity, **overrides) -> "FluidRunParams":
        """The physics (with the stage's ``gravity``, stage units/s²) and the grid spec of
        checked settings; ``overrides``: other :class:`FluidParams` fields (e.g.
        ``scheme="semi-lagrangian"``)."""
        s = settings
        p = FluidParams(viscosity=float(s.fluid_viscosity), buoyancy=float(s.fluid_buoyancy),
                        cooling=float(s.fluid_cooling), ambient=float(s.fluid_ambient_temperature),
                        gravity=tuple(np.asarray(gravity, dtype=float)))
        grid = GridSpec(where=s.path, resolution=s.fluid_resolution, boundary=s.fluid_boundary,
                        domain_min=s.fluid_domain_min, domain_max=s.fluid_domain_max)
        return cls(physics=replace(p, **overrides), grid=grid, enabled=bool(s.fluid_enabled))
