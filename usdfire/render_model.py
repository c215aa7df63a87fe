"""Plain data of what the renderer draws, read from a composed stage by
:mod:`usdfire.stage.render_read` and turned into Mitsuba objects by ``render/``.

Nothing here imports ``pxr`` or ``mitsuba``: a renderer test can build these
records by hand. Lengths are stage units, times are time codes unless named
otherwise, matrices are numpy 4×4 **column-vector** transforms (x_world = M · x).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdfire.model import Grid, Look


#: a flame's root width as a fraction of its length: the flames solver writes
#: widths tapering from this to 0 at the tip, and the renderer falls back to it
#: for flames written without widths
WIDTH_RATIO: float = 0.25

#: base colour of a prim without material or displayColor (linear RGB)
DEFAULT_GREY = np.array([0.18, 0.18, 0.18])


@dataclass
class TextureRef:
    """A ``UsdUVTexture`` feeding ``diffuseColor``."""

    file: str                      #: resolved path ("" when it does not resolve)
    asset: str                     #: the asset path as authored
    shader: str                    #: path of the UsdUVTexture prim
    output: str = "rgb"            #: connected output: rgb, r, g, b or a
    scale: np.ndarray = field(default_factory=lambda: np.ones(4))
    bias: np.ndarray = field(default_factory=lambda: np.zeros(4))
    color_space: str = "auto"      #: sourceColorSpace: auto, sRGB or raw
    wrap_s: str = "repeat"
    wrap_t: str = "repeat"


@dataclass
class SurfaceColor:
    """A prim's base colour as its material describes it."""

    fallback: np.ndarray                  #: (V, 3) displayColor or grey
    colors: np.ndarray | None = None      #: (V, 3) from a constant diffuseColor
    texture: TextureRef | None = None     #: with :attr:`st`
    st: np.ndarray | None = None          #: (V, 2) texture coordinates
    material: str = ""                    #: bound material path ("" when none)
    problem: str = ""                     #: why the material could not be read


@dataclass
class CameraData:
    """A ``UsdGeom.Camera`` at one time code.

    fov_x: horizontal field of view in degrees, 2 atan(H / 2f) (0, 180);
    near, far: clipping range (near ≥ 1e-5); to_world: the camera's own USD
    transform (looks down −Z, +Y up), before the flip into Mitsuba's frame."""

    path: str
    fov_x: float
    near: float
    far: float
    to_world: np.ndarray


@dataclass
class MeshData:
    """A ``UsdGeom.Mesh``: the control cage, fan-triangulated, orientation applied.

    points: (V, 3) local positions; tris: (T, 3) vertex indices, right-handed;
    to_world: local → world; color: the :class:`SurfaceColor`
    its material gives; color_scope: the root layer it came
    from (one material warning per scope); ignition: (V,) ``fire:ignitionTime``
    time codes (+inf = never) or None; burn_duration: seconds, > 0;
    scheme: the subdivision scheme (``catmullClark``, ``loop``, ``bilinear``, ``none``);
    corner_normals: (T, 3, 3) authored normals per triangle corner (local space) or
    None; ignition_lattice: (level, (T, K) time codes) arrival times inside every
    triangle (:mod:`usdfire.fields.arrival`) or None."""

    path: str
    points: np.ndarray
    tris: np.ndarray
    to_world: np.ndarray
    color: SurfaceColor
    color_scope: str = ""
    ignition: np.ndarray | None = None
    burn_duration: float = 4.0
    scheme: str = "catmullClark"
    corner_normals: np.ndarray | None = None
    ignition_lattice: tuple | None = None


@dataclass
class ShapeData:
    """A ``Sphere`` or ``Cube`` gprim: kind ``"sphere"`` or ``"cube"``, to_world maps
    the unit shape ([-1, 1]³ or the unit sphere) to the world; color: its SurfaceColor."""

    path: str
    kind: str
    to_world: np.ndarray
    color: SurfaceColor
    color_scope: str = ""


@dataclass
class LightData:
    """A ``UsdLux`` light as the schema defines it (:mod:`usdfire.stage.lights`).

    kind: ``distant``, ``sphere``, ``disk``, ``rect``, ``cylinder``, ``dome``, or
    ``unsupported`` (a light type the renderer does not draw: portal, geometry,
    plugin); radiance: (3,) emitted radiance in nits (linear RGB), intensity ·
    2^exposure · color (· blackbody(colorTemperature) when enabled) / sizeFactor
    when ``normalize`` is on (the world-space area of an area light, π sin²θmax
    of a distant light); point_intensity: (3,) radiant intensity of a
    ``treatAsPoint`` sphere (the sphere's radiance × its projected area π r²),
    stage units²; radius (sphere, disk, cylinder), width and height (rect),
    length (cylinder): local stage units, before ``to_world``; angle: a distant
    light's angular diameter, degrees in [0, 180); texture: resolved file of
    ``inputs:texture:file`` ("" when none) with texture_format (``latlong``) and
    pole ("Y" or "Z": the dome's top pole in its local frame); unsupported:
    what the light asks for that the renderer does not do (warned once, by name).
    """

    path: str
    kind: str
    to_world: np.ndarray
    radiance: np.ndarray
    radius: float = 0.0
    treat_as_point: bool = False
    width: float = 0.0
    height: float = 0.0
    length: float = 0.0
    angle: float = 0.0
    point_intensity: np.ndarray | None = None
    texture: str = ""
    texture_format: str = "latlong"
    pole: str = "Y"
    unsupported: tuple = ()


@dataclass
class InstanceGroup:
    """One prototype drawn many times (a native instance prototype or a
    PointInstancer prototype): its prims once, in the prototype's own space
    (MeshData/ShapeData, to_world relative to the prototype root), and one
    (4, 4) prototype → world matrix per copy in ``transforms`` (K, 4, 4)."""

    key: str                                       #: prototype path (shared by its copies)
    prims: list = field(default_factory=list)      #: [(path, MeshData | ShapeData)]
    transforms: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    instances: list = field(default_factory=list)  #: path of each copy (instance root or instancer[i])


@dataclass
class FlameSkeletons:
    """One frame of flame skeletons (the ``<sim>/Flames`` BasisCurves), world space.

    points: (P, 3) world positions, stage units, each curve root first;
    counts: (C,) vertices per curve (≥ 2; shorter curves are dropped);
    widths: (C,) flame diameter per curve (stage units) or None;
    age: (C,) seconds or None; detached: (C,) bool or None;
    ids: (C,) int, the ``fire:id`` of each flame (stable over frames), or None.
    """

    points: np.ndarray
    counts: np.ndarray
    widths: np.ndarray | None = None
    age: np.ndarray | None = None
    detached: np.ndarray | None = None
    ids: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        self.counts = np.asarray(self.counts, dtype=np.int64).reshape(-1)
        if self.counts.sum() != len(self.points):
            raise ValueError(f"Flames: curveVertexCounts sum {self.counts.sum()} != "
                             f"{len(self.points)} points")
        if np.any(self.counts < 0):
            raise ValueError("Flames: negative curveVertexCounts")
        if self.widths is not None:
            self.widths = np.asarray(self.widths, dtype=np.float64).reshape(-1)

    @property
    def offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.counts)[:-1]]).astype(np.int64)

    @property
    def lengths(self) -> np.ndarray:
        """(C,) arc length d of each skeleton."""
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        # zero the "segments" that jump from one curve's tip to the next root
        ends = np.cumsum(self.counts)[:-1] - 1
        seg[ends[ends < len(seg)]] = 0.0
        cs = np.concatenate([[0.0], np.cumsum(seg)])
        off = self.offsets
        last = off + np.maximum(self.counts - 1, 0)
        return cs[last] - cs[off]

    def __len__(self) -> int:
        return int(self.counts.size)


@dataclass
class RenderFrame:
    """Everything the renderer needs of one time code.

    prims: every visible, non-guide ``Imageable`` in traversal order (instance
    proxies included), each with its record (MeshData, ShapeData, LightData) or
    None when it draws nothing (native instances are not expanded here: their
    prototypes are in ``instances``, except a de-instanced copy, which is a
    plain prim); camera: None = frame the bounds; up_axis: "Y" or "Z"; fps:
    time codes per second; sim_path: the FireSimulation prim the flames
    belong to ("" when none)."""

    time: float
    fps: float
    up_axis: str
    prims: list = field(default_factory=list)
    flames: FlameSkeletons | None = None
    look: Look = field(default_factory=Look)
    camera: CameraData | None = None
    sim_path: str = ""
    meters_per_unit: float = 1.0                   #: the stage's metersPerUnit (records made by hand: metres)
    instances: list = field(default_factory=list)  #: InstanceGroup per prototype
    exposure_scale: float = 1.0                    #: the camera's linear exposure (ComputeLinearExposureScale)


@dataclass
class SmokeData:
    """``<sim>/Smoke``: density and temperature grids, fire:look:exposure (stops)."""

    path: str
    density: Grid
    temperature: Grid
    exposure: float = 0.0


@dataclass
class BurnData:
    """``<sim>/Burn/<fuel>``: remaining material density; combustible of its fuel."""

    path: str
    density: Grid
    combustible: bool = True


@dataclass
class ParticleData:
    """``<sim>/Particles``: positions (N, 3), widths (N,), fire:temperature (N,),
    and the sim's fire:look:intensity (≥ 0)."""

    path: str
    points: np.ndarray
    widths: np.ndarray
    temperature: np.ndarray
    intensity: float = 1.0


@dataclass
class VolumeFrame:
    """The simulated volumes of one time code, in stage traversal order per kind."""

    up_axis: str
    smoke: list = field(default_factory=list)
    voxel: list = field(default_factory=list)      #: BurnData and ParticleData, per sim in order
    meters_per_unit: float = 1.0                   #: the stage's metersPerUnit
