"""The frame job of ``usdfire render``: frames of a composed stage to PNG/EXR files.

``usdfire render STAGE -o out/frame.####.png --frames A:B --spp N --resolution WxH
[--camera /World/Cam] [--scheduler local:N|tls://host:port] [--overwrite]`` is
:func:`render_main`. One frame is one task (:func:`render_frame_task`: open the
stage, read the frame's records, render them with :mod:`usdfire.render`, write the
file atomically), the same function in-process and on a Dask worker. This is the
place where the stage, the farm and the renderer meet; the renderer itself knows
none of them.
"""
from __future__ import annotations

import re
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np


def frame_path(pattern: str, frame: float, decimals: int | None = None) -> str:
    """Replace the run of ``#`` in ``pattern`` by the frame number, padded to the
    run's length (``out/f.####.png`` → ``out/f.0012.png``); no ``#``: insert
    ``.NNNN`` before the extension. Fractional frames keep their decimals
    (``decimals``, default the fewest that write ``frame`` exactly): the rule of
    :mod:`usdfire.frames` (``f.1000.5.png``)."""
    from usdfire.frames import format_frame, frame_decimals

    d = frame_decimals([frame]) if decimals is None else decimals
    m = re.search(r"#+", pattern)
    if m:
        return pattern[:m.start()] + format_frame(frame, d, len(m.group())) + pattern[m.end():]
    p = Path(pattern)
    return str(p.with_name(f"{p.stem}.{format_frame(frame, d)}{p.suffix}"))


@dataclass(frozen=True)
class RenderJob:
    """Everything a frame task needs, small and picklable: absolute paths and numbers.

    ``output``: image pattern (``####`` = frame; ``.png`` 8-bit sRGB or ``.exr``
    linear, multi-layer); ``options``: :class:`usdfire.render.frame.FrameOptions`; ``resolution``: (width, height) pixels; ``spp``: samples per pixel
    (>= 1); ``camera``: a UsdGeom.Camera path or None for the first camera.
    """

    stage_path: str
    output: str
    spp: int
    resolution: tuple[int, int]
    camera: str | None = None
    variant: str | None = None
    force_scalar: bool = False
    decimals: int | None = None      # frame-number decimals in file names (:mod:`usdfire.frames`)
    options: object = None           # render.frame.FrameOptions (layers, alpha, denoise, motion blur); None = RGB

    def frame_file(self, frame: float) -> str:
        return frame_path(self.output, frame, self.decimals)


def frame_seed(frame: float) -> int:
    """The sampler seed of a frame: a function of the frame number only (its whole
    part), so a frame's samples do not depend on which worker renders it or in
    which order."""
    return int(np.floor(frame)) & 0xFFFFFFFF


def _prepare_process(job: RenderJob) -> None:
    """The Mitsuba variant, and the renderer's thread count when the cluster
    asked for one (``local:N`` shares the cores out)."""
    import usdfire  # noqa: F401  (schema registered before any stage is opened)
    from usdfire.farm.cluster import apply_thread_limit
    from usdfire.render.scene import ensure_variant, pick_variant

    ensure_variant(pick_variant(job.variant, job.force_scalar))
    apply_thread_limit()


def _open_stage(path: str):
    """The stage at ``path``, opened by :func:`usdfire.stage.query.open_stage` (a file USD
    cannot open is a :class:`~usdfire.stage.problems.StageError`; the renderer itself
    never imports ``pxr``)."""
    from usdfire.stage.query import open_stage

    return open_stage(path)


def render_frame_task(job: RenderJob, frame: float) -> dict:
    """Render one frame of ``job`` and write it atomically; usable in-process and
    as a Dask task. The stage comes from this process's cache (opened once per
    worker, not per frame). Returns ``{"frame", "path", "stage_opens"}``."""
    _prepare_process(job)
    from usdfire.farm.frames import atomic_file
    from usdfire.farm.worker_cache import cached_open, opens
    from usdfire.render.frame import FrameOptions, save_image
    from usdfire.render_stage import render_layers

    stage = cached_open(job.stage_path, _open_stage)
    opt = job.options or FrameOptions.for_output(job.output)
    img = render_layers(stage, float(frame), tuple(job.resolution), spp=job.spp, camera=job.camera,
                        seed=frame_seed(frame), options=opt)
    out = job.frame_file(frame)
    with atomic_file(out) as tmp:
        save_image(img, str(tmp), opt)
    return {"frame": frame, "path": out, "stage_opens": opens(job.stage_path)}


def frame_tasks(job: RenderJob, frames: list[float], after: str | None = None,
                prefix: str = "frame") -> list:
    """One :class:`usdfire.farm.tasks.Task` per frame of ``job``."""
    from usdfire.farm.tasks import Task

    return [Task(f"{prefix} {f:g}", render_frame_task, (job, float(f)), after=after) for f in frames]


def make_job(stage_path: str, output: str, spp: int, resolution: tuple[int, int],
             camera: str | None = None, variant: str | None = None,
             force_scalar: bool = False, options=None) -> RenderJob:
    """A checked :class:`RenderJob` with absolute paths; ``ValueError`` naming the bad value."""
    if spp < 1:
        raise ValueError(f"--spp must be >= 1, got {spp}")
    w, h = resolution
    if w < 1 or h < 1:
        raise ValueError(f"--resolution must be positive, got {w}x{h}")
    if not str(output).lower().endswith((".png", ".exr")):
        raise ValueError(f"{output}: output must end in .png or .exr")
    from usdfire.render.scene import pick_variant

    pick_variant(variant, force_scalar)
    return RenderJob(str(Path(stage_path).resolve()), str(Path(output).resolve()), int(spp),
                     (int(w), int(h)), camera, variant, force_scalar, options=options)


def render_main(stage_path: str, output: str, frames: tuple[int, int] | None, spp: int,
                resolution: tuple[int, int], camera: str | None, force_scalar: bool = False,
                variant: str | None = None, scheduler: str | None = None,
                overwrite: bool = False, progress: bool = True, alpha: bool = False,
                half: bool = False, denoise: bool = False, aov: tuple = (),
                motion_blur: float = 0.0, force: bool = False) -> int:
    """Render frames ``A..B`` (inclusive time codes; None = the stage's range) of
    ``stage_path`` to ``output`` (PNG or EXR by extension, ``####`` = frame).
    ``alpha``/``half``/``denoise``/``aov``/``motion_blur``: see
    :meth:`usdfire.render.frame.FrameOptions.for_output`. The memory of a frame is
    estimated first (:mod:`usdfire.render_preflight`); a job over the available
    memory is refused with the numbers (exit 1) unless ``force``.

    Each frame is a task (:func:`render_frame_task`), run in this process or, with
    ``scheduler`` (``local:N`` or ``tls://host:port``), on a Dask cluster. Frames
    whose file already exists are skipped unless ``overwrite``. Returns
    (:mod:`usdfire.exitcodes`) 0 when every frame was written, 1 on bad input,
    2 for a ``variant``, ``scheduler`` or frame option that cannot be used, 3 when
    some frames failed (listed on stderr). A scheduler that cannot be used
    raises :class:`usdfire.farm.secure.SchedulerRefused` before any frame is
    written (the command line makes it exit code 5)."""
    from usdfire import exitcodes as X

    from usdfire.farm.cluster import parse_scheduler

    try:
        import usdfire  # noqa: F401
        from usdfire.render.frame import FrameOptions
        from usdfire.render.scene import ensure_variant, pick_variant

        ensure_variant(pick_variant(variant, force_scalar))

        spec = parse_scheduler(scheduler) if scheduler else None
        options = FrameOptions.for_output(output, alpha=alpha, half=half, denoise=denoise, aov=aov,
                                          motion_blur=motion_blur)
    except ValueError as e:          # a --variant, --scheduler or frame option the command line should not have asked for
        print(f"usdfire render: {e}", file=sys.stderr)
        return X.USAGE
    try:
        from usdfire.farm.frames import frames_to_render, stale_temps
        from usdfire.farm.tasks import failure_lines, run_tasks
        from usdfire.frames import frame_codes, frame_decimals

        job = make_job(stage_path, output, spp, resolution, camera, variant, force_scalar, options)
        if not Path(stage_path).exists():
            raise ValueError(f"{stage_path}: no such file")
        if frames is None:
            from usdfire.stage.render_read import frame_range

            frames = frame_range(_open_stage(job.stage_path))
        a, b, step = (*frames, 1.0)[:3]          # --frames A:B:STEP renders every STEP-th frame
        if b < a:
            raise ValueError(f"--frames {a:g}:{b:g}: end before start")
        codes = frame_codes(float(a), float(b), float(step))
        job = replace(job, decimals=frame_decimals(codes))
        if codes:
            from usdfire.stage.render_read import missing_vdb_files

            missing = missing_vdb_files(_open_stage(job.stage_path), codes[0], codes[-1])
            if missing:
                raise ValueError(f"{stage_path}: {len(missing)} .vdb file(s) of frames {a:g}:{b:g} are "
                                 "missing:\n  " + "\n  ".join(missing[:20])
                                 + ("\n  ..." if len(missing) > 20 else ""))
        _preflight(job, codes, options, force)
        paths = {f: job.frame_file(f) for f in codes}
        todo = frames_to_render(paths, overwrite)
        if len(todo) < len(paths):
            print(f"usdfire render: {len(paths) - len(todo)} of {len(paths)} frame(s) already "
                  f"written, skipped (--overwrite renders them again)", file=sys.stderr)
        for f in todo:
            for tmp in stale_temps(paths[f]):
                tmp.unlink(missing_ok=True)
        if not todo:
            return X.OK
        outcomes = run_tasks(frame_tasks(job, todo), spec, desc="render", unit="frame",
                             progress=progress)
    except ValueError as e:
        print(f"usdfire render: {e}", file=sys.stderr)
        return X.STAGE_ERRORS
    failed = failure_lines(outcomes)
    if failed:
        print(f"usdfire render: {len(failed)} of {len(outcomes)} frame(s) failed:", file=sys.stderr)
        for line in failed:
            print(f"  {line}", file=sys.stderr)
        return X.FAILED
    return X.OK


def _preflight(job: RenderJob, codes: list[float], options, force: bool) -> None:
    """Estimate a frame's memory (:func:`usdfire.stage.render_counts.render_estimate`): refused
    (``ValueError`` with the numbers) over the available memory unless ``force``."""
    from usdfire.render_preflight import check_render
    from usdfire.stage.render_counts import render_estimate

    est = render_estimate(_open_stage(job.stage_path), codes, job.resolution, job.spp,
                          aovs=bool(options and options.aovs))
    check_render(est, force)
