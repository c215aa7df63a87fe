"""``usdfire render``: frames of a composed stage to PNG/EXR, plus a contact sheet.

The lead wires ``usdfire render STAGE -o out/frame.####.png --frames A:B --spp N
--resolution WxH [--camera /World/Cam] [--scheduler local:N|tcp://host:port]
[--overwrite]`` to :func:`render_main`. One frame is one task
(:func:`render_frame_task`), the same function in-process and on a Dask worker.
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


def pick_variant(variant: str | None, force_scalar: bool) -> str:
    """``variant`` or the backend's (llvm_ad_rgb / cuda_ad_rgb); scalar variants
    are refused unless ``force_scalar`` (they run one ray at a time, and the
    layered-flames march is written for vectorised variants)."""
    from usdfire.backend import MITSUBA_VARIANT
    import mitsuba as mi

    v = variant or MITSUBA_VARIANT
    if v not in mi.variants():
        raise ValueError(f"Mitsuba variant {v!r} is not available; have {mi.variants()}")
    if v.startswith("scalar_") and not force_scalar:
        raise ValueError(f"Mitsuba variant {v!r} is scalar (one ray at a time, far too slow for "
                         f"ray-marched flames); use llvm_ad_rgb or cuda_ad_rgb, or pass "
                         f"force_scalar=True (--force-scalar) to insist")
    return v


@dataclass(frozen=True)
class RenderJob:
    """Everything a frame task needs, small and picklable: absolute paths and numbers.

    ``output``: image pattern (``####`` = frame; ``.png`` 8-bit sRGB or ``.exr``
    linear, multi-layer); ``options``: :class:`render.frame.FrameOptions`; ``resolution``: (width, height) pixels; ``spp``: samples per pixel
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
    import mitsuba as mi
    import usdfire  # noqa: F401  (schema registered before any stage is opened)
    from usdfire.farm.cluster import apply_thread_limit

    v = pick_variant(job.variant, job.force_scalar)
    if mi.variant() != v:
        mi.set_variant(v)
    apply_thread_limit()


def _open_stage(path: str):
    """The stage at ``path``, opened by :mod:`usdfire.stage.render_read` (the renderer
    itself never imports ``pxr``)."""
    from usdfire.stage.render_read import open_stage

    return open_stage(path)


def render_frame_task(job: RenderJob, frame: float) -> dict:
    """Render one frame of ``job`` and write it atomically; usable in-process and
    as a Dask task. The stage comes from this process's cache (opened once per
    worker, not per frame). Returns ``{"frame", "path", "stage_opens"}``."""
    _prepare_process(job)
    from render.frame import FrameOptions, render_layers, save_image
    from render.stage_volumes import volumes_at
    from usdfire.farm.frames import atomic_file
    from usdfire.farm.worker_cache import cached_open, opens

    stage = cached_open(job.stage_path, _open_stage)
    t = float(frame)
    opt = job.options or FrameOptions.for_output(job.output)
    vols = (lambda tc: volumes_at(stage, tc)) if opt.motion_blur > 0 else volumes_at(stage, t)
    img = render_layers(stage, t, tuple(job.resolution), spp=job.spp, camera=job.camera,
                        seed=frame_seed(frame), volumes=vols, options=opt)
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
    pick_variant(variant, force_scalar)
    return RenderJob(str(Path(stage_path).resolve()), str(Path(output).resolve()), int(spp),
                     (int(w), int(h)), camera, variant, force_scalar, options=options)


def render_main(stage_path: str, output: str, frames: tuple[int, int] | None, spp: int,
                resolution: tuple[int, int], camera: str | None, force_scalar: bool = False,
                variant: str | None = None, scheduler: str | None = None,
                overwrite: bool = False, progress: bool = True, alpha: bool = False,
                half: bool = False, denoise: bool = False, aov: tuple = (),
                motion_blur: float = 0.0) -> int:
    """Render frames ``A..B`` (inclusive time codes; None = the stage's range) of
    ``stage_path`` to ``output`` (PNG or EXR by extension, ``####`` = frame).
    ``alpha``/``half``/``denoise``/``aov``/``motion_blur``: see
    :meth:`render.frame.FrameOptions.for_output`.

    Each frame is a task (:func:`render_frame_task`), run in this process or, with
    ``scheduler`` (``local:N`` or ``tcp://host:port``), on a Dask cluster. Frames
    whose file already exists are skipped unless ``overwrite``. Returns
    (:mod:`usdfire.exitcodes`) 0 when every frame was written, 1 on bad input,
    2 for a ``variant``, ``scheduler`` or frame option that cannot be used, 3 when
    some frames failed (listed on stderr)."""
    from usdfire import exitcodes as X

    from usdfire.farm.cluster import parse_scheduler

    try:
        import usdfire  # noqa: F401
        import mitsuba as mi

        mi.set_variant(pick_variant(variant, force_scalar))
        from render.frame import FrameOptions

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
        paths = {f: job.frame_file(f) for f in codes}
        todo = frames_to_render(paths, overwrite)
        if len(todo) < len(paths):
            print(f"usdfire render: {len(paths) - len(todo)} of {len(paths)} frame(s) already "
                  f"written, skipped (--overwrite renders them again)", file=sys.stderr)
        for f in todo:
            for tmp in stale_temps(paths[f]):
                tmp.unlink(missing_ok=True)
        if not todo:
            return 0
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


def contact_sheet(pngs: list[str], out_png: str, columns: int = 4, thumb_width: int = 240) -> str:
    """Tile PNG frames (resized to ``thumb_width``) into one PNG; returns its path."""
    import mitsuba as mi
    from render.scene import ensure_variant
    from render.frame import load_png

    ensure_variant()
    if not pngs:
        raise ValueError("contact_sheet: no images")
    thumbs = []
    for p in pngs:
        a = load_png(p)
        h = max(1, round(a.shape[0] * thumb_width / a.shape[1]))
        bmp = mi.Bitmap(a.astype(np.float32)).resample([thumb_width, h])
        thumbs.append(np.clip(np.array(bmp), 0, 255).round().astype(np.uint8))
    th = max(t.shape[0] for t in thumbs)
    cols = min(columns, len(thumbs))
    rows = -(-len(thumbs) // cols)
    sheet = np.zeros((rows * th, cols * thumb_width, 3), np.uint8)
    for i, t in enumerate(thumbs):
        r, c = divmod(i, cols)
        sheet[r * th:r * th + t.shape[0], c * thumb_width:(c + 1) * thumb_width] = t[..., :3]
    Path(out_png).parent.mkdir(parents=True, exist_ok=True)
    mi.Bitmap(sheet).write(str(out_png))
    return str(out_png)
