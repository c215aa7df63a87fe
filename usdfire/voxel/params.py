"""The voxel-fire solver's parameters (:class:`VoxelParams`), built from the settings.

Plain frozen data; :func:`usdfire.voxel.pipeline.simulate` takes it as given (the
settings were range-checked when the stage was read, or by
:func:`usdfire.solver_params.check` for inputs built without a stage).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from usdfire.fields.speed import SpreadParams
from usdfire.model import AMBIENT_K, Settings


@dataclass(frozen=True)
class VoxelParams:
    """The voxel-fire solver's parameters (SI where stated; stage units otherwise).

    :meth:`from_settings` fills the first three from the ``FireSimulation``
    settings; the rest are tunables not (yet) in the schema.
    """

    spread: SpreadParams = field(default_factory=SpreadParams)  #: ``fire:spread:*``
    seed: int = 0                     #: ``fire:seed``
    #: s, > 0: life of a flame particle. No schema attribute of its own yet: the
    #: builder takes ``fire:flames:lifetime`` (what the voxel fire always used).
    particle_lifetime: float = 1.0

    padding: int = 6                  #: air voxels around the objects
    voxel_size: float | None = None   #: None: smallest input voxel size
    tau: float = 0.6                  #: LBM relaxation time (> 0.5)
    u_lattice_max: float = 0.1        #: lattice speed of the largest expected speed
    buoyant_speed: float = 1.5        #: m/s, expected plume speed (sets dt_lb with the wind)
    buoyancy: float = 0.5             #: Boussinesq factor β
    t_ambient: float = AMBIENT_K      #: K
    t_flame: float = 1400.0           #: K, particles at birth and heat source
    cooling: float = 4.0              #: 1/s, heat-field relaxation to ambient
    particle_rate: float = 20.0       #: particles / s per emitter
    particle_rise: float = 0.3        #: m/s, initial speed along the normal per unit fuel
    particle_drag_time: float = 0.05  #: s
    max_particles: int = 200_000
    band_voxels: float = 4.0          #: distance field kept within ± this many voxels
    max_substeps: int = 16

    @classmethod
    def from_settings(cls, settings: Settings, **tunables) -> "VoxelParams":
        """``fire:spread:*``, ``fire:seed`` and the particle lifetime (``fire:flames:lifetime``)
        of checked settings, plus ``tunables`` (other fields, e.g. ``padding=3``)."""
        return cls(spread=SpreadParams.from_settings(settings), seed=int(settings.seed),
                   particle_lifetime=float(settings.flames_lifetime), **tunables)
