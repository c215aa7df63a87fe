"""Bounds before work: estimated memory and work of each solver, checked before any allocation.

``usdfire info`` prints :meth:`Estimate.lines`; ``usdfire info`` and ``simulate``
refuse a run whose estimate exceeds the memory the machine has available, with
the numbers, unless ``--force`` is given (:func:`usdfire.stage.read.read_with_estimate`).

The estimates are upper-bound style sums of what each solver holds at once
(bytes per cell measured on this code; see the constants) plus what the run
accumulates over its frames (curves, points and flame skeletons are kept for
the output layer until it is written). Work is frames × sub-steps (× cells or
particles where that is the unit). No ``pxr`` here: the numbers come in from
:mod:`usdfire.stage.read`.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

from usdfire import limits

#: stable fluids: bytes per cell held at once (MAC velocity, scalars, MacCormack
#: temporaries, multigrid hierarchy, PCG vectors, per-frame numpy copies);
#: measured 170-220 B/cell at 64^3-112^3
FLUID_BYTES_PER_CELL = 220
#: voxel fire: two D3Q19 float32 lattices (152 B), ~35 float fields per voxel and the
#: float64 resampling temporaries of the domain build; a 1.1e7-voxel domain peaked near 9 GB
VOXEL_BYTES_PER_CELL = 800
#: one flame particle kept for one frame (float64 skeleton + float32 layer copy + widths/age)
FLAME_PARTICLE_FRAME_BYTES = 64
#: one voxel-fire particle kept for one frame (position, velocity, temperature; numpy + layer)
VOXEL_PARTICLE_FRAME_BYTES = 80
#: one front-curve vertex kept for one frame (numpy float64 + float32 layer copy)
FRONT_VERTEX_FRAME_BYTES = 48
#: one surface-fuel vertex held by the front solver (topology, arrival times, trimesh copy)
SURFACE_BYTES_PER_VERTEX = 600
#: voxelizing a mesh fuel: 4^3 finer shell + filled matrices (bool, then float32 copies) per voxel
VOXELIZE_BYTES_PER_VOXEL = 64 * 9
#: fixed cost of the process (Python, USD, Dr.Jit/LLVM), not counted against the estimate
BASE_BYTES = 700 * 2 ** 20


@dataclass
class SolverEstimate:
    name: str
    memory_bytes: float
    work: float                 #: frames × sub-steps (× unit)
    detail: str                 #: what the numbers are made of


@dataclass
class Estimate:
    """Memory and work of one run, per solver."""

    frames: int
    solvers: list[SolverEstimate] = field(default_factory=list)
    available_bytes: int | None = None

    @property
    def memory_bytes(self) -> float:
        return sum(s.memory_bytes for s in self.solvers)

    @property
    def over_memory(self) -> bool:
        return self.available_bytes is not None and self.memory_bytes > self.available_bytes

    #: what the numbers are of ("" for a run, " per frame" for a render) and the way out
    per = ""
    advice = ("lower the resolution (fire:fluid:resolution, fire:fuel:voxelSize, the VDB's voxel size) "
              "or the frame range, or run with --force")

    def _head(self, avail: str) -> str:
        return (f"preflight: ~{_size(self.memory_bytes)} estimated for {self.frames} frames "
                f"({avail} available; plus ~{_size(BASE_BYTES)} for the process)")

    def _part(self, s: SolverEstimate) -> str:
        return f"  {s.name}: ~{_size(s.memory_bytes)}, work {s.work:.3g} ({s.detail})"

    def lines(self) -> list[str]:
        avail = "unknown" if self.available_bytes is None else _size(self.available_bytes)
        return [self._head(avail)] + [self._part(s) for s in self.solvers]

    def refusal(self) -> str:
        parts = ", ".join(f"{s.name} ~{_size(s.memory_bytes)}" for s in self.solvers)
        return (f"estimated memory{self.per} ~{_size(self.memory_bytes)} ({parts}) exceeds the "
                f"{_size(self.available_bytes or 0)} this machine has available; {self.advice}")


def _size(n: float) -> str:
    for unit, scale in (("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def available_memory() -> int | None:
    """Bytes the process may still allocate: MemAvailable, capped by a cgroup limit if any."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    try:
        with open("/sys/fs/cgroup/memory.max") as f:
            lim = f.read().strip()
        with open("/sys/fs/cgroup/memory.current") as f:
            used = int(f.read().strip())
        if lim.isdigit():
            room = int(lim) - used
            avail = room if avail is None else min(avail, room)
    except (OSError, ValueError):
        pass
    if avail is None and hasattr(os, "sysconf"):
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError):
            avail = None
    return avail


@dataclass
class VolumeSpec:
    """A voxel fuel before it is read: world bounds (stage units) and voxel size."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    voxel_size: float
    voxelized: bool = False      #: a mesh voxelized at read time (trimesh fills it 4x finer)


def _cells(v: VolumeSpec) -> float:
    n = 1.0
    for a in range(3):
        n *= math.ceil((v.hi[a] - v.lo[a]) / v.voxel_size) + 5
    return n


def estimate(*, frames: int, fps: float, surface_vertices: list[int], surface_area: float,
             flames_enabled: bool, flames_density: float, flames_segments: int, flames_lifetime: float,
             volumes: list[VolumeSpec], fluid_enabled: bool, fluid_resolution: tuple[int, int, int],
             voxel_padding: int = 6, voxel_max_particles: int = 200_000,
             wind_grid_voxels: list[int] = (), available_bytes: int | None = None,
             motion_bytes: float = 0.0) -> Estimate:
    """Estimate each enabled solver. Lengths in stage units, ``flames_density`` per stage unit²;
    ``wind_grid_voxels``: dense voxel count of each ``field`` wind's VDB grid (vec3 float32);
    ``motion_bytes``: the pose tables of the moving surface fuels
    (:func:`usdfire.stage.posed.sample_codes` samples x vertices x 24 bytes)."""
    est = Estimate(frames=frames, available_bytes=available_bytes)
    if motion_bytes > 0:
        est.solvers.append(SolverEstimate("posed surfaces", float(motion_bytes), 0.0,
                                          "pose of every moving fuel at each sample"))
    if wind_grid_voxels:
        n = float(sum(wind_grid_voxels))
        est.solvers.append(SolverEstimate("wind fields", n * 12, 0.0,
                                          f"{len(wind_grid_voxels)} VDB vec3 grid(s), {n:.3g} voxels"))
    if surface_vertices:
        v = sum(surface_vertices)
        mem = v * SURFACE_BYTES_PER_VERTEX + 2 * v * frames * FRONT_VERTEX_FRAME_BYTES
        est.solvers.append(SolverEstimate("surface fronts", mem, float(frames),
                                          f"{len(surface_vertices)} fuel(s), {v} vertices × {frames} frames, "
                                          f"≤ {limits.SURFACE_MAX_SUBSTEPS_PER_FRAME} sub-steps a frame"))
        if flames_enabled and flames_lifetime > 0:
            flames = flames_density * surface_area
            n_particles = flames * (flames_segments + 1)
            sub = max(1, math.ceil(8.0 / (fps * flames_lifetime)))
            preroll = math.ceil(1.2 * flames_lifetime * fps)
            mem = n_particles * frames * FLAME_PARTICLE_FRAME_BYTES
            est.solvers.append(SolverEstimate(
                "flames", mem, float((frames + preroll) * sub * n_particles),
                f"up to {flames:.3g} flames × {flames_segments + 1} particles, ({frames} + {preroll} "
                f"pre-roll) frames × {sub} sub-step(s)"))
    if volumes:
        h = min(v.voxel_size for v in volumes)
        lo = [min(v.lo[a] for v in volumes) for a in range(3)]
        hi = [max(v.hi[a] for v in volumes) for a in range(3)]
        shape = [int(math.ceil((hi[a] - lo[a]) / h)) + 1 + 2 * voxel_padding for a in range(3)]
        cells = float(shape[0]) * shape[1] * shape[2]
        mem = cells * VOXEL_BYTES_PER_CELL + voxel_max_particles * frames * VOXEL_PARTICLE_FRAME_BYTES
        # voxelizing a mesh: trimesh's shell and filled matrices at 4x the resolution, as float32
        mem += max((_cells(v) * VOXELIZE_BYTES_PER_VOXEL for v in volumes if v.voxelized), default=0.0)
        est.solvers.append(SolverEstimate(
            "voxel fire", mem, cells * frames * limits.VOXEL_MAX_SUBSTEPS_PER_FRAME,
            f"grid {'×'.join(map(str, shape))} ({cells:.3g} voxels) × {frames} frames × "
            f"≤ {limits.VOXEL_MAX_SUBSTEPS_PER_FRAME} sub-steps"))
    if fluid_enabled:
        cells = float(fluid_resolution[0]) * fluid_resolution[1] * fluid_resolution[2]
        est.solvers.append(SolverEstimate(
            "stable fluids", cells * FLUID_BYTES_PER_CELL,
            cells * frames * limits.FLUID_MAX_SUBSTEPS_PER_FRAME,
            f"grid ≤ {'×'.join(map(str, fluid_resolution))} ({cells:.3g} cells) × {frames} frames × "
            f"≤ {limits.FLUID_MAX_SUBSTEPS_PER_FRAME} sub-steps"))
    return est
