"""The surface-front solver's parameters (:class:`SurfaceParams`), built from the settings.

Plain frozen data; :func:`usdfire.surface.pipeline.simulate` takes it as given
(the settings were range-checked when the stage was read, or by
:func:`usdfire.solver_params.check` for inputs built without a stage). The
speed law's coefficients are shared with the voxel fronts, so they live on the
floor (:class:`usdfire.fields.speed.SpreadParams`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from usdfire.fields.speed import SpreadParams
from usdfire.model import Settings


@dataclass(frozen=True)
class SurfaceParams:
    """What :func:`usdfire.surface.pipeline.simulate` reads besides the stage inputs."""

    spread: SpreadParams = field(default_factory=SpreadParams)   #: ``fire:spread:*``

    @classmethod
    def from_settings(cls, settings: Settings) -> "SurfaceParams":
        """``fire:spread:*`` of checked settings (speed in stage units/s)."""
        return cls(spread=SpreadParams.from_settings(settings))
