"""``usdfire fit STAGE --target IMAGE --frame F -o LOOK.usda``: the command.

Stage → one differentiable frame per target (:mod:`usdfire.fit.frames`) →
Adam on the look (:func:`usdfire.render.optimise.fit_look`) → a layer over STAGE with
only the fitted ``fire:look:*`` opinions on the FireSimulation prim (written
atomically; STAGE is only read), plus ``<out>.loss.png`` and
``<out>.triptych.png`` beside it. Exit codes: :mod:`usdfire.exitcodes`.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

LAYER_SUFFIXES = (".usda", ".usd", ".usdc")


def _targets_for(targets: list[str], pairs: list[tuple[float, str | None]]) -> list[str]:
    """One target path per (frame, camera): a ``####`` pattern is expanded per
    frame; otherwise as many targets as pairs, in order (frames, then cameras)."""
    from usdfire.frames import frame_decimals
    from usdfire.render_job import frame_path

    if len(targets) == 1 and "#" in targets[0]:
        d = frame_decimals([f for f, _ in pairs])
        return [frame_path(targets[0], f, d) for f, _ in pairs]
    if len(targets) != len(pairs):
        raise ValueError(f"{len(targets)} --target image(s) for {len(pairs)} frame × camera pair(s): "
                         "give one per frame (frames first, then cameras), or one with #### for the frame")
    return list(targets)


def side_files(output: str | Path) -> tuple[Path, Path]:
    """(loss curve PNG, triptych PNG) written beside the output layer."""
    out = Path(output)
    return out.with_name(out.stem + ".loss.png"), out.with_name(out.stem + ".triptych.png")


def fit_main(stage_path: str, targets: list[str], output: str, frames: list[float],
             cameras: list[str] | None = None, params=None, resolution=None, spp: int = 8,
             iterations: int = 100, mask: str | None = None, target_layer: str | None = None,
             sim: str | None = None, lr: float = 0.08, progress: bool = True) -> int:
    """Run a fit (module doc); returns an exit code of :mod:`usdfire.exitcodes`."""
    from usdfire import exitcodes as X

    try:
        import usdfire  # noqa: F401  (schema registered before any stage is opened)
        from usdfire.render.optimise import DEFAULT_PARAMS, EXPOSURE, Target, check_params, fit_look
        from usdfire.fit.frames import fit_frame
        from usdfire.render.fit_targets import load_mask, load_target
        from usdfire.stage.look import read_look
        from usdfire.stage.problems import StageError
        from usdfire.stage.query import open_stage, require_simulation

        names = check_params(params or DEFAULT_PARAMS)
        out = Path(output)
        if out.suffix.lower() not in LAYER_SUFFIXES:
            raise ValueError(f"-o {output}: the fitted layer must end in {', '.join(LAYER_SUFFIXES)}")
        if out.resolve() == Path(stage_path).resolve():
            raise ValueError(f"-o {output}: would overwrite the input stage (fit never writes it)")
        if not Path(stage_path).is_file():
            raise ValueError(f"{stage_path}: no such file")
        if not frames:
            raise ValueError("--frame or --frames: no frame to fit")
        if not (np.isfinite(lr) and lr > 0):
            raise ValueError(f"--lr must be > 0, got {lr}")
    except ValueError as e:
        print(f"usdfire fit: {e}", file=sys.stderr)
        return X.USAGE
    try:
        stage = open_stage(stage_path)
        sim_prim = require_simulation(stage, sim, ": nothing to fit")
        look0 = read_look(sim_prim)
        pairs = [(float(f), c) for f in frames for c in (cameras or [None])]
        paths = _targets_for(targets, pairs)
        fit_targets, fframes = [], []
        res = resolution
        for (f, cam), tpath in zip(pairs, paths):
            img, layer = load_target(tpath, res, target_layer)
            res = res or (img.shape[1], img.shape[0])
            ff = fit_frame(stage, f, res, cam)
            m = load_mask(mask, res) if mask else None
            fit_targets.append(Target(ff.basis, img, m, layer, tpath, ff.smooth))
            fframes.append(ff)
        if not any(ff.has_flames for ff in fframes):
            raise ValueError(f"{stage_path}: no flames at frame(s) {', '.join(f'{f:g}' for f in frames)}: "
                             "nothing for the look to change")
        if EXPOSURE in names and not any(ff.has_smoke for ff in fframes):
            raise ValueError(f"{sim_prim.GetPath()}: fire:look:exposure scales the smoke's glow, and "
                             "the fitted frames have no Smoke volume: it has no effect to fit")
    except StageError as e:
        for p in e.problems:
            print(str(p), file=sys.stderr)
        return X.STAGE_ERRORS
    except ValueError as e:
        print(f"usdfire fit: {e}", file=sys.stderr)
        return X.STAGE_ERRORS

    try:
        result = _run(fit_targets, look0, names, iterations, spp, lr, progress)
        _write(stage_path, out, str(sim_prim.GetPath()), result, look0)
        loss_png, trip_png = side_files(out)
        _reports(result, fit_targets[0], look0, spp, loss_png, trip_png)
    except (ValueError, OSError) as e:
        print(f"usdfire fit: {e}; nothing written" if not out.exists() else f"usdfire fit: {e}",
              file=sys.stderr)
        return X.FAILED
    _print_summary(result, look0, out, loss_png, trip_png)
    return X.OK


def _run(targets, look0, names, iterations, spp, lr, progress):
    from tqdm import tqdm

    from usdfire.render.optimise import fit_look

    bar = tqdm(total=iterations, desc="fit", unit="it", disable=not progress, file=sys.stderr)

    def step(i, loss):
        bar.update(1)
        bar.set_postfix(loss=f"{loss:.4g}")

    try:
        return fit_look(targets, look0, names, iterations, spp, lr, progress=step)
    finally:
        bar.close()


def _write(stage_path, out: Path, sim_path: str, result, look0) -> None:
    """The fitted layer (atomic), checked by reading the composed look back."""
    from usdfire.stage.fit_layer import write_fit_layer

    doc = (f"usdfire fit: {', '.join(result.params)} fitted to the target image(s); "
           f"{result.tie}; final loss {result.losses[-1]:.4g}")
    write_fit_layer(stage_path, out, sim_path, result.params, result.intensity, result.colors,
                    result.exposure, doc, result.thresholds)


def fitted_look(look0, result):
    """``look0`` with the fitted numbers of ``result``."""
    import dataclasses

    th = look0.layer_thresholds if result.thresholds is None else np.asarray(result.thresholds, float)
    return dataclasses.replace(look0, intensity=float(result.intensity),
                               layer_colors=np.asarray(result.colors, float),
                               exposure=float(result.exposure), layer_thresholds=th)


def _reports(result, target, look0, spp, loss_png, trip_png) -> None:
    from usdfire.render.fit_render import constant_vars
    from usdfire.fit.report import loss_curve_png, triptych_png

    loss_curve_png(result.losses, loss_png)
    seed = 10_000_019                                    # fresh samples, not ones the fit saw
    fitted = fitted_look(look0, result)
    before = np.array(target.basis(seed, 4 * spp).image(constant_vars(look0), target.layer))
    after = np.array(target.basis(seed, 4 * spp, fitted).image(constant_vars(fitted, look0), target.layer))
    triptych_png(target.image, before, after, trip_png)


def _print_summary(result, look0, out, loss_png, trip_png) -> None:
    from usdfire.render.optimise import COLORS, EXPOSURE, INTENSITY, THRESHOLDS

    print(f"fitted {', '.join(result.params)}  ({result.tie})")
    print(f"  loss {result.losses[0]:.4g} -> {result.losses[-1]:.4g} over {len(result.losses)} iterations")
    if INTENSITY in result.params:
        print(f"  fire:look:intensity   {look0.intensity:.4g} -> {result.intensity:.4g}")
    if COLORS in result.params:
        for k, (a, b) in enumerate(zip(np.asarray(look0.layer_colors), result.colors)):
            print(f"  fire:look:layerColors[{k}]  ({', '.join(f'{x:.3f}' for x in a)}) -> "
                  f"({', '.join(f'{x:.3f}' for x in b)})")
    if EXPOSURE in result.params:
        print(f"  fire:look:exposure    {look0.exposure:.4g} -> {result.exposure:.4g}")
    if THRESHOLDS in result.params:
        print(f"  fire:look:layerThresholds  {np.round(look0.layer_thresholds, 3).tolist()} -> "
              f"{np.round(result.thresholds, 3).tolist()}  (smoothed layers, see docs/fit.md)")
    print(f"wrote {out}  (sublayers the stage; only the fitted opinions)")
    print(f"loss curve {loss_png}; target / before / after {trip_png}")
