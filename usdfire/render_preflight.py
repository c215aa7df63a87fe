"""Bounds before a render: estimated memory of one frame, checked before any is built.

``usdfire render`` refuses a job whose estimate exceeds the memory the machine
has available, with the numbers, unless ``--force``; ``usdfire info`` prints
:meth:`RenderEstimate.lines`. Frames are rendered one at a time per process,
so the estimate is the largest frame's, not a sum over frames.

What a frame holds at once (bytes per item measured on this code, see the constants):

* **geometry**: every *unique* triangle after subdivision (one per prototype
  for instanced copies, :mod:`usdfire.stage.instances`) in Mitsuba's mesh and
  BVH plus the numpy refinement temporaries, and a small record per instance;
* **flame field**: the baked flame field, at most ``max_voxels`` voxels;
* **volumes**: the dense voxels of the simulated VDB grids of the frame, as
  emissive volumes (extinction, emission, the float64 lighting temporaries);
* **film**: the film's channels (3, or 15 with AOVs) and the wavefront of
  width × height × spp samples.

No ``pxr`` here: the counts come in from :func:`usdfire.stage.render_counts.render_counts`.
"""
from __future__ import annotations

from usdfire.preflight import BASE_BYTES, Estimate, SolverEstimate, _size
# subdivision levels of a smooth cage and the triangle cap per mesh: the renderer's own
from usdfire.render.subdivision import DEFAULT_LEVELS as SUBDIV_LEVELS
from usdfire.render.subdivision import MAX_TRIANGLES as SUBDIV_MAX_TRIANGLES

#: one refined triangle in Mitsuba (float32 positions/colour, uint32 faces, BVH) plus the
#: trimesh/numpy refinement temporaries (float64); measured ~250 B (24 expanded copies of a
#: 20480-triangle prop peaked 117 MB above the same layout instanced), kept conservative
BYTES_PER_TRIANGLE = 400
#: one instance record (Mitsuba instance + transform + dictionary entry)
BYTES_PER_INSTANCE = 4096
#: one voxel of the baked flame field (the float32 texture and the float64 bake temporaries)
FIELD_BYTES_PER_VOXEL = 48
#: one dense voxel of a simulated volume as an emissive volume (float32 σ and emission
#: uploaded as textures, float64 gradient and lighting temporaries)
VOLUME_BYTES_PER_VOXEL = 120
#: one film channel value (float32, with the developed copy and the numpy copy)
FILM_BYTES_PER_CHANNEL = 16
#: one sample of the wavefront (ray, sampler and march-loop state); 320×180 at 4 and 16 spp
#: (0.23e6 and 0.92e6 samples) peaked within 1 MB of each other, so < 2 B; kept conservative
BYTES_PER_SAMPLE = 32


def refined_triangles(cage_triangles: int, smooth: bool = True) -> int:
    """Triangles a cage of ``cage_triangles`` becomes (×4 per level, below the cap)."""
    t = int(cage_triangles)
    if not smooth:
        return t
    for _ in range(SUBDIV_LEVELS):
        if t * 4 > SUBDIV_MAX_TRIANGLES:
            break
        t *= 4
    return t


class RenderEstimate(Estimate):
    """Memory of the largest frame of a render job, per part (``solvers`` holds the parts)."""

    @property
    def parts(self) -> list[SolverEstimate]:
        return self.solvers

    per = " per frame"
    advice = "lower --resolution or --spp, make repeated props instanceable, or run with --force"

    def _head(self, avail: str) -> str:
        return (f"render preflight: ~{_size(self.memory_bytes)} estimated per frame, {self.frames} frame(s) "
                f"({avail} available; plus ~{_size(BASE_BYTES)} for the process)")

    def _part(self, p: SolverEstimate) -> str:
        return f"  {p.name}: ~{_size(p.memory_bytes)} ({p.detail})"


def estimate_render(*, frames: int, mesh_triangles: list[int], smooth: list[bool], copies: int,
                    expanded_triangles: int, resolution: tuple[int, int], spp: int, aovs: bool,
                    flames: bool, max_voxels: int, volume_voxels: int,
                    available_bytes: int | None = None) -> RenderEstimate:
    """The estimate of one frame: ``mesh_triangles`` of each unique mesh (cage) with
    ``smooth`` (it is subdivided), ``copies`` instance copies, ``expanded_triangles``
    the cage triangles were every copy expanded (shown, not counted)."""
    est = RenderEstimate(frames=int(frames), available_bytes=available_bytes)
    tris = sum(refined_triangles(t, s) for t, s in zip(mesh_triangles, smooth))
    est.parts.append(SolverEstimate(
        "geometry", tris * BYTES_PER_TRIANGLE + copies * BYTES_PER_INSTANCE, 0.0,
        f"{len(mesh_triangles)} unique mesh(es), {tris:.3g} triangles after subdivision, {copies} instance "
        f"copies (expanded they would be {expanded_triangles:.3g} cage triangles)"))
    if flames:
        est.parts.append(SolverEstimate("flame field", max_voxels * FIELD_BYTES_PER_VOXEL, 0.0,
                                        f"≤ {max_voxels:.3g} voxels"))
    if volume_voxels:
        est.parts.append(SolverEstimate("volumes", volume_voxels * VOLUME_BYTES_PER_VOXEL, 0.0,
                                        f"{volume_voxels:.3g} dense voxels of the simulated grids"))
    w, h = resolution
    ch = 15 if aovs else 3
    est.parts.append(SolverEstimate(
        "film", w * h * ch * FILM_BYTES_PER_CHANNEL + w * h * spp * BYTES_PER_SAMPLE, 0.0,
        f"{w}×{h}, {ch} channels, {spp} spp ({w * h * spp:.3g} samples in flight)"))
    return est


def check_render(est: RenderEstimate, force: bool) -> None:
    """``ValueError`` with :meth:`RenderEstimate.refusal` when over memory and not ``force``."""
    if est.over_memory and not force:
        raise ValueError(est.refusal())
