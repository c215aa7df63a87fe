"""Plain solver inputs and the output sink: what flows between USD and the solvers.

Nothing here imports ``pxr``. :mod:`usdfire.stage.read` builds these objects
from a stage; the solvers (``surface``, ``flames``, ``fluid``, ``voxel``) take
them and push their results into an :class:`OutputSink`, which
:mod:`usdfire.stage.write` implements on a USD layer (and
:class:`MemorySink` implements in memory, for tests).

Conventions (everything solver-side):

* lengths in **stage units** (``metersPerUnit`` converts; speeds read from the
  schema in m/s are already converted to stage units per second);
* time in **seconds since the simulation's start** (``timeCodesPerSecond``
  converts; :class:`FrameClock` maps frames to both);
* world space: transforms are applied, ``gravity`` points down the stage's
  up axis and has magnitude 9.81 m/s² expressed in stage units/s²;
* temperature in Kelvin.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

#: air temperature far from the fire, Kelvin (20 °C): the fallback of
#: ``fire:fluid:ambientTemperature`` and the default of every solver and splat that
#: needs an ambient temperature
AMBIENT_K = 293.15

#: ignitionTime written for vertices the front never reached (time codes).
NEVER_IGNITED: float = float("inf")


@dataclass
class StageInfo:
    """Stage-level metadata copied to every output layer."""

    path: str                    #: file path of the input layer ("" for in-memory)
    default_prim: str            #: e.g. "World" ("" when unset)
    up_axis: str                 #: "Y" or "Z"
    meters_per_unit: float       #: metres per stage unit, > 0
    time_codes_per_second: float  #: frames per second, > 0
    start_time_code: float
    end_time_code: float

    @property
    def up(self) -> np.ndarray:
        """Unit up vector of the stage."""
        return np.array([0.0, 1.0, 0.0]) if self.up_axis == "Y" else np.array([0.0, 0.0, 1.0])

    @property
    def gravity(self) -> np.ndarray:
        """Gravity acceleration in stage units/s² (9.81 m/s² down the up axis)."""
        return -self.up * (9.81 / self.meters_per_unit)


#: how a surface fuel moves over the run (``usdfire info`` prints it per fuel)
MOTION_KINDS = ("static", "transformed", "deforming", "skinned")


@dataclass
class MeshMotion:
    """A surface fuel's posed vertex positions over the run, on fixed topology.

    ``points[k]`` is the world-space pose (stage units) at ``times[k]``
    (seconds since the simulation's start, strictly increasing); between
    samples the pose is linear in time per vertex (what USD does between the
    time samples of ``points``; for animated transforms and skinning the
    samples are dense enough that the chord error is small, see
    :mod:`usdfire.stage.posed`), and it is held outside the sampled span.
    ``kind`` is one of :data:`MOTION_KINDS` (never "static": a static fuel
    has no motion).
    """

    kind: str
    times: np.ndarray    #: (S,) float64 seconds, S >= 1
    points: np.ndarray   #: (S, V, 3) float64 world space, stage units

    def _bracket(self, t: float) -> tuple[int, int, float]:
        ts = self.times
        if t <= ts[0] or ts.size == 1:
            return 0, 0, 0.0
        if t >= ts[-1]:
            return ts.size - 1, ts.size - 1, 0.0
        k = int(np.searchsorted(ts, t, side="right")) - 1
        return k, k + 1, float((t - ts[k]) / (ts[k + 1] - ts[k]))

    def points_at(self, t: float) -> np.ndarray:
        """(V, 3) posed points at ``t`` seconds."""
        a, b, w = self._bracket(float(t))
        if w == 0.0:
            return self.points[a]
        return self.points[a] + w * (self.points[b] - self.points[a])

    def velocity_at(self, t: float) -> np.ndarray:
        """(V, 3) vertex velocities at ``t`` seconds (stage units/s; 0 outside the span)."""
        ts = self.times
        if ts.size < 2 or t < ts[0] or t > ts[-1]:
            return np.zeros_like(self.points[0])
        k = min(int(np.searchsorted(ts, t, side="right")) - 1, ts.size - 2)
        return (self.points[k + 1] - self.points[k]) / (ts[k + 1] - ts[k])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) world box of every sampled pose."""
        return self.points.min(axis=(0, 1)), self.points.max(axis=(0, 1))


@dataclass
class RigidMotion:
    """A volume fuel's rigid pose over the run, relative to its pose at the start.

    ``matrices[k]`` (4x4, column-vector convention) maps a world point of the
    start pose (stage units) to where the stage's local-to-world puts it at
    ``times[k]`` (seconds since the start, strictly increasing; ``matrices[0]``
    is the identity when ``times[0]`` is 0). Between samples the matrix is
    linear in time per entry (the rule :class:`MeshMotion` uses per vertex),
    held outside the span. ``kind`` is "transformed".
    """

    kind: str
    times: np.ndarray     #: (S,) float64 seconds, S >= 1
    matrices: np.ndarray  #: (S, 4, 4) float64

    def matrix_at(self, t: float) -> np.ndarray:
        """(4, 4) start pose -> world at ``t`` seconds."""
        ts = self.times
        if t <= ts[0] or ts.size == 1:
            return self.matrices[0]
        if t >= ts[-1]:
            return self.matrices[-1]
        k = int(np.searchsorted(ts, t, side="right")) - 1
        w = float((t - ts[k]) / (ts[k + 1] - ts[k]))
        return self.matrices[k] + w * (self.matrices[k + 1] - self.matrices[k])

    def rate_at(self, t: float) -> np.ndarray:
        """(4, 4) d(matrix)/dt at ``t`` seconds (1/s; 0 outside the span): the world
        velocity of a start-pose point x is ``rate_at(t) @ (x, 1)``."""
        ts = self.times
        if ts.size < 2 or t < ts[0] or t > ts[-1]:
            return np.zeros((4, 4))
        k = min(int(np.searchsorted(ts, t, side="right")) - 1, ts.size - 2)
        return (self.matrices[k + 1] - self.matrices[k]) / (ts[k + 1] - ts[k])


@dataclass
class FuelMesh:
    """A surface fuel: a world-space triangle mesh with per-vertex fuel properties.

    ``points`` keeps the input mesh's vertex order, so per-vertex results can be
    written back on an ``over`` of the input prim.
    """

    path: str                 #: prim path on the stage, e.g. "/World/Sphere"
    name: str                 #: prim name, used for output prim names
    points: np.ndarray        #: (V, 3) float64, world space, stage units
    faces: np.ndarray         #: (F, 3) int64 triangles (polygons fan-triangulated)
    density: np.ndarray       #: (V,) float64 fuel density, >= 0 (0 = nothing burns)
    oxygen: np.ndarray        #: (V,) float64 oxygen supply factor, >= 0
    burn_duration: float      #: seconds a point burns before it is burnt out, > 0
    combustible: bool = True  #: False: never ignites
    face_polygon: np.ndarray | None = None  #: (F,) index of the source polygon of each triangle
    #: posed surface over the run (None: static); ``points`` is then its pose at t = 0 s
    motion: MeshMotion | None = None

    @property
    def motion_kind(self) -> str:
        return self.motion.kind if self.motion is not None else "static"

    def points_at(self, t: float) -> np.ndarray:
        """(V, 3) world points at ``t`` seconds since the start (``points`` when static)."""
        return self.points if self.motion is None else self.motion.points_at(t)

    def velocity_at(self, t: float) -> np.ndarray:
        """(V, 3) vertex velocities at ``t`` seconds, stage units/s (0 when static)."""
        return np.zeros_like(self.points) if self.motion is None else self.motion.velocity_at(t)

    @property
    def vertex_count(self) -> int:
        return int(self.points.shape[0])


@dataclass
class FuelVolume:
    """A volumetric fuel: a dense material-density grid in world space.

    Voxel ``[i, j, k]`` has its centre at ``index_to_world @ (i, j, k, 1)``.
    """

    path: str
    name: str
    density: np.ndarray        #: (nx, ny, nz) float32 material density
    index_to_world: np.ndarray  #: (4, 4) float64, column-vector convention
    isovalue: float            #: material surface is density == isovalue
    burn_duration: float       #: seconds
    fuel_density: float        #: FireFuelAPI fuel density (scales the spread), >= 0
    oxygen: float              #: oxygen supply factor, >= 0
    combustible: bool = True
    field_path: str = ""       #: the OpenVDBAsset the density came from
    file_path: str = ""        #: resolved .vdb file
    #: rigid pose over the run (None: static); ``index_to_world`` is then the pose at t = 0 s
    motion: RigidMotion | None = None

    @property
    def motion_kind(self) -> str:
        return self.motion.kind if self.motion is not None else "static"

    @property
    def voxel_size(self) -> np.ndarray:
        return np.linalg.norm(self.index_to_world[:3, :3], axis=0)


@dataclass
class Ignition:
    """Ignition seeds projected onto the surface of their target fuel."""

    path: str
    target: str                #: prim path of the fuel it ignites
    points: np.ndarray         #: (K, 3) seeds in world space before projection
    surface_points: np.ndarray  #: (K, 3) closest points on the target's surface
    faces: np.ndarray          #: (K,) triangle index of each projected seed (-1 for volumes)
    time: float                #: ignition time, seconds since the simulation's start


@dataclass
class WindBasis:
    """One wind basis field V_i with its strength b_i(t).

    ``speed_times``/``speed_values`` are the time samples of ``fire:wind:speed``
    (seconds since the simulation's start, stage units per second); b_i(t)
    interpolates them linearly and holds the end values outside. Spatial evaluation lives in
    :mod:`usdfire.fields.wind` (``evaluate_basis``, ``user_wind``), so that the
    full set of wind types is in one module and this one stays plain data.
    """

    path: str
    type: str                  #: uniform | vortex | radial | turbulence | field
    origin: np.ndarray         #: (3,) world position of the prim's origin
    direction: np.ndarray      #: (3,) unit direction (uniform) or axis (vortex), world space
    speed_times: np.ndarray    #: (S,) seconds
    speed_values: np.ndarray   #: (S,) stage units / s
    radius: float              #: falloff radius, stage units; 0 = unbounded
    frequency: float           #: turbulence spatial frequency, 1 / stage unit
    seed: int = 0
    grid: np.ndarray | None = None          #: type "field": (nx, ny, nz, 3) float32 velocity
    grid_index_to_world: np.ndarray | None = None  #: (4, 4) for ``grid``
    field_file: str = ""

    def strength(self, t: float | np.ndarray) -> np.ndarray:
        """b_i(t): the animated speed at time ``t`` (seconds), stage units / s."""
        if self.speed_times.size == 1:
            return np.broadcast_to(self.speed_values[0], np.shape(t)).astype(float)
        return np.interp(t, self.speed_times, self.speed_values)


@dataclass
class Look:
    """Flame appearance (``fire:look:*``), innermost layer first.

    isovalue v > 0 (outer flame surface I = v); layer_thresholds (K,) field
    values > 0, innermost (highest) first; layer_colors (K, 3) linear RGB >= 0;
    intensity >= 0. All dimensionless (no unit conversion).
    :func:`usdfire.stage.look.read_look` is the one reader of these attributes and
    :func:`usdfire.stage.look.look_problems` their one check.
    """

    isovalue: float = 4.0
    layer_colors: np.ndarray = field(default_factory=lambda: np.array(
        [[1.0, 0.88, 0.42], [1.0, 0.5, 0.1], [0.75, 0.14, 0.02]]))
    layer_thresholds: np.ndarray = field(default_factory=lambda: np.array([16.0, 8.0, 4.0]))  # innermost first
    intensity: float = 1.0
    exposure: float = 0.0     #: stops, blackbody emission of hot gas is scaled by 2**exposure


@dataclass
class Settings:
    """``FireSimulation`` settings, units converted (stage units, seconds)."""

    path: str
    start_time_code: float
    end_time_code: float
    time_codes_per_second: float
    seed: int = 0
    spread_speed: float = 0.05          #: stage units / s
    spread_wind_factor: float = 1.0
    spread_slope_factor: float = 1.0
    flames_enabled: bool = True
    flames_density: float = 200.0       #: flames per stage unit² (converted from per m²)
    flames_segments: int = 8
    flames_lifetime: float = 1.0        #: seconds
    flames_peak_length: float = 0.2     #: stage units
    flames_detach_rate: float = 0.1     #: 1 / s
    flames_buoyancy: float = 0.0        #: rise speed, stage units / s; 0 = automatic sqrt(|g| * peak)
    fluid_enabled: bool = False
    fluid_resolution: tuple[int, int, int] = (64, 64, 64)
    fluid_boundary: str = "fixed"
    fluid_viscosity: float = 0.0        #: stage units² / s
    fluid_buoyancy: float = 0.033       #: stage units / s² per Kelvin above ambient
    fluid_cooling: float = 1.5          #: 1 / s
    fluid_ambient_temperature: float = AMBIENT_K  #: Kelvin
    fluid_heat_rate: float = 3000.0     #: Kelvin / s injected at flame points
    fluid_smoke_rate: float = 4.0       #: smoke density / s injected at flame points
    fluid_domain_min: np.ndarray | None = None  #: (3,) world, or None = auto-fit
    fluid_domain_max: np.ndarray | None = None
    look: Look = field(default_factory=Look)


@dataclass
class FrameClock:
    """The frames a simulation writes: time codes and the matching seconds.

    Solver time is **seconds since the simulation's start**: the first
    written frame (``origin``, the start time code) is t = 0. Every
    time-dependent input (ignition times, wind speed samples, turbulence) is
    read on this clock, so renumbering a shot (frames 1001.. instead of 1..)
    changes nothing but the time codes the results are written at.
    """

    codes: np.ndarray    #: (T,) time codes, one per written frame
    fps: float           #: timeCodesPerSecond
    origin: float = 0.0  #: the time code at t = 0 s (the simulation's start)

    @classmethod
    def from_range(cls, start: float, end: float, fps: float) -> "FrameClock":
        n = int(np.floor(end - start + 1e-9)) + 1
        return cls(codes=start + np.arange(max(n, 1), dtype=np.float64), fps=float(fps),
                   origin=float(start))

    @property
    def seconds(self) -> np.ndarray:
        return (self.codes - self.origin) / self.fps

    def to_code(self, seconds: float | np.ndarray) -> np.ndarray:
        return np.asarray(seconds, dtype=np.float64) * self.fps + self.origin


@dataclass
class SimInputs:
    """Everything a simulation reads from a stage."""

    stage: StageInfo
    settings: Settings
    fuels: list[FuelMesh] = field(default_factory=list)
    volumes: list[FuelVolume] = field(default_factory=list)
    ignitions: list[Ignition] = field(default_factory=list)
    winds: list[WindBasis] = field(default_factory=list)

    @property
    def gravity(self) -> np.ndarray:
        return self.stage.gravity

    @property
    def clock(self) -> FrameClock:
        s = self.settings
        return FrameClock.from_range(s.start_time_code, s.end_time_code, s.time_codes_per_second)

    def ignitions_of(self, fuel_path: str) -> list[Ignition]:
        return [ig for ig in self.ignitions if ig.target == fuel_path]


class OutputSink(Protocol):
    """Where solvers put their results; :mod:`usdfire.stage.write` writes them to USD.

    Paths are relative to the simulation prim (e.g. ``"Fronts/Sphere"``) unless
    they start with "/" (an input prim, for overs). ``time`` is a time code.
    """

    def curves(self, path: str, time: float, points: np.ndarray, counts: np.ndarray, *,
               wrap: str = "nonperiodic", widths: np.ndarray | None = None,
               uniform_primvars: dict[str, np.ndarray] | None = None) -> None:
        """One time sample of a linear BasisCurves (points (P,3), counts (C,); ``widths``
        (P,) per vertex or a scalar: one constant width, stage units)."""

    def points(self, path: str, time: float, points: np.ndarray, *,
               widths: np.ndarray | None = None,
               primvars: dict[str, np.ndarray] | None = None,
               ids: np.ndarray | None = None, velocities: np.ndarray | None = None) -> None:
        """One time sample of a Points prim (vertex-interpolated primvars; ``widths`` (N,)
        or a scalar: one constant width; ``ids`` (N,) int64 unique per particle across
        frames, ``velocities`` (N, 3) stage units/s)."""

    def vertex_primvar(self, mesh_path: str, name: str, values: np.ndarray,
                       time: float | None = None) -> None:
        """A per-vertex float primvar on an ``over`` of an input mesh."""

    def arrival_lattice(self, mesh_path: str, level: int, values: np.ndarray) -> None:
        """Arrival times (time codes, +inf = never) on the level-``level`` lattice of
        every fan triangle of an input mesh, (T, K) (:mod:`usdfire.fields.arrival`),
        on an ``over`` of that mesh."""

    def volume(self, path: str, time: float, grids: dict[str, "Grid"]) -> None:
        """One frame of a UsdVol Volume; each grid becomes a field and a .vdb file."""

    def mesh(self, path: str, time: float, points: np.ndarray, faces: np.ndarray) -> None:
        """One time sample of a triangle mesh (e.g. a marching-cubes flame surface)."""


@dataclass
class Grid:
    """A dense grid to be written as an OpenVDB grid.

    ``data`` is (nx, ny, nz) for a float grid or (nx, ny, nz, 3) for a vec3
    grid; voxel ``[i, j, k]`` is centred at ``origin + (i, j, k) * voxel_size``.
    """

    data: np.ndarray
    voxel_size: float          #: stage units, > 0 (uniform voxels)
    origin: np.ndarray         #: (3,) world position of voxel (0, 0, 0)'s centre
    grid_class: str = "fog"    #: "fog" (fogVolume) or "level_set"
    metadata: dict = field(default_factory=dict)

    @property
    def index_to_world(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] *= self.voxel_size
        m[:3, 3] = self.origin
        return m


@dataclass
class MemorySink:
    """An :class:`OutputSink` that keeps every call in memory (tests, benchmarks)."""

    records: dict = field(default_factory=dict)

    def _add(self, kind: str, path: str, time, payload: dict) -> None:
        self.records.setdefault((kind, path), {})[time] = payload

    def curves(self, path, time, points, counts, *, wrap="nonperiodic", widths=None,
               uniform_primvars=None):
        self._add("curves", path, time, dict(points=np.asarray(points), counts=np.asarray(counts),
                                             wrap=wrap, widths=widths,
                                             uniform_primvars=uniform_primvars or {}))

    def points(self, path, time, points, *, widths=None, primvars=None, ids=None, velocities=None):
        self._add("points", path, time, dict(points=np.asarray(points), widths=widths,
                                             primvars=primvars or {}, ids=ids, velocities=velocities))

    def vertex_primvar(self, mesh_path, name, values, time=None):
        self._add("primvar", f"{mesh_path}.{name}", time, dict(values=np.asarray(values)))

    def arrival_lattice(self, mesh_path, level, values):
        self._add("lattice", mesh_path, None, dict(level=int(level), values=np.asarray(values)))

    def volume(self, path, time, grids):
        self._add("volume", path, time, dict(grids=grids))

    def mesh(self, path, time, points, faces):
        self._add("mesh", path, time, dict(points=np.asarray(points), faces=np.asarray(faces)))

    def get(self, kind: str, path: str) -> dict:
        """All time samples recorded for one output: {time: payload}."""
        return self.records.get((kind, path), {})
