"""``usdfire`` command line: check / info / simulate / render / wedge / fit / plugin-path.

Thin ``main() -> int`` over library code. Bad input exits 1 with one line per
problem naming the prim and attribute; nothing is written on failure. Exit
codes: :mod:`usdfire.exitcodes` (0 ok, 1 the input has errors, 2 usage, 3 the
run failed, 4 the output is busy, 5 the scheduler cannot be used, 130
interrupted).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from usdfire import exitcodes as X


def _print_problems(problems, stream=None) -> None:
    for p in problems:
        print(str(p), file=stream or sys.stderr)


def cmd_check(args) -> int:
    from usdfire.messages import sort_key
    from usdfire.stage.diagnostics import usd_diagnostic_problems
    from usdfire.stage.read import open_stage
    from usdfire.stage.problems import StageError, errors
    from usdfire.stage.validate import check

    try:
        stage = open_stage(args.stage)
    except StageError as exc:
        _print_problems(exc.problems)
        return X.STAGE_ERRORS
    if getattr(args, "deinstance", False):
        from usdfire.stage.instancing import deinstance

        for root in deinstance(stage):
            print(f"deinstanced {root} for this check (simulate --deinstance authors instanceable = "
                  "false in the output layer only)")
    problems = check(stage, args.sim, strict=getattr(args, "strict", False))
    problems = sorted(problems + usd_diagnostic_problems(getattr(args, "verbose", False)), key=sort_key)
    _print_problems(problems, sys.stdout)
    n_err = len(errors(problems))
    print(f"{args.stage}: {n_err} error(s), {len(problems) - n_err} warning(s)")
    return X.STAGE_ERRORS if n_err else X.OK


#: names of common stage units (metersPerUnit -> name), for lengths printed beside metres
UNIT_NAMES = {1.0: "m", 0.1: "dm", 0.01: "cm", 0.001: "mm", 1000.0: "km", 0.0254: "in", 0.3048: "ft"}


def unit_name(mpu: float) -> str:
    """"cm" for 0.01, ... or "units" for a metersPerUnit without a common name."""
    return next((n for v, n in UNIT_NAMES.items() if abs(v - mpu) <= 1e-9 * v), "units")


def _metres(values, mpu: float, digits: int = 3):
    import numpy as np

    return (np.asarray(values, dtype=np.float64) * mpu).round(digits + max(0, round(-np.log10(mpu)))).tolist()


def describe(inputs) -> list[str]:
    """Human-readable summary of what would be simulated: lengths in metres, the stage's
    own units beside them; every list sorted by prim path."""
    s, st = inputs.settings, inputs.stage
    mpu = st.meters_per_unit
    unit = unit_name(mpu)
    here = "" if unit == "m" else f" ({unit})"

    def both(values, digits: int = 3) -> str:
        import numpy as np

        stage_units = np.asarray(values, dtype=np.float64).round(digits).tolist()
        return f"{_metres(values, mpu, digits)} m" + ("" if unit == "m" else f" = {stage_units} {unit}")

    lines = [f"stage: {st.path}  upAxis={st.up_axis} metersPerUnit={mpu:g}{here} "
             f"timeCodesPerSecond={st.time_codes_per_second:g}",
             f"simulation: {s.path or '(none authored: schema defaults)'}  frames "
             f"{s.start_time_code:g}..{s.end_time_code:g} ({len(inputs.clock.codes)} frames)  seed={s.seed}",
             f"  spread: {s.spread_speed * mpu:g} m/s  windFactor={s.spread_wind_factor:g} "
             f"slopeFactor={s.spread_slope_factor:g}",
             f"  flames: {'on' if s.flames_enabled else 'off'}  {s.flames_density / mpu ** 2:g}/m²  "
             f"n={s.flames_segments}  lifetime={s.flames_lifetime:g} s  "
             f"peak={s.flames_peak_length * mpu:g} m  detach={s.flames_detach_rate:g}/s",
             f"  fluid: {'on' if s.fluid_enabled else 'off'}  resolution={s.fluid_resolution} "
             f"boundary={s.fluid_boundary}"]
    for f in sorted(inputs.fuels, key=lambda f: f.path):
        lo, hi = f.points.min(0), f.points.max(0)
        lines.append(f"surface fuel {f.path}: {f.vertex_count} vertices, {len(f.faces)} triangles, "
                     f"density {f.density.min():g}..{f.density.max():g}, burn {f.burn_duration:g} s, "
                     f"{'combustible' if f.combustible else 'NON-combustible'}, "
                     f"{f.motion_kind}, bounds {both([lo, hi])}")
    for v in sorted(inputs.volumes, key=lambda v: v.path):
        lines.append(f"volume fuel {v.path}: grid {v.density.shape}, voxel {both(v.voxel_size, 4)}, "
                     f"isovalue {v.isovalue:g}, {'combustible' if v.combustible else 'NON-combustible'}, "
                     f"{v.motion_kind}")
    for ig in sorted(inputs.ignitions, key=lambda i: i.path):
        lines.append(f"ignition {ig.path} -> {ig.target}: {len(ig.points)} seed(s) "
                     f"at t={ig.time:g} s after the start, "
                     f"projected {both(ig.surface_points)}")
    for w in sorted(inputs.winds, key=lambda w: w.path):
        lines.append(f"wind {w.path}: {w.type} dir={w.direction.round(3).tolist()} "
                     f"speed(t)={(w.speed_values * mpu).round(3).tolist()} m/s")
    return lines


def cmd_info(args) -> int:
    from usdfire.stage.read import open_stage, read_with_estimate
    from usdfire.stage.problems import StageError

    try:
        stage = open_stage(args.stage)
        if args.deinstance:
            from usdfire.stage.instancing import deinstance

            for root in deinstance(stage):
                print(f"deinstanced {root} (simulate --deinstance authors instanceable = false "
                      "in the output layer only)")
        inputs, estimate = read_with_estimate(stage, args.sim, strict=args.strict, force=args.force)
    except StageError as exc:
        _print_problems(exc.problems)
        return X.STAGE_ERRORS
    print("\n".join(describe(inputs) + estimate.lines() + _render_lines(stage)))
    return X.OK


def _render_lines(stage) -> list[str]:
    """The render preflight of the stage's frame range at ``render``'s default resolution and spp."""
    from usdfire.frames import frame_codes
    from usdfire.stage.render_counts import render_estimate

    codes = frame_codes(float(stage.GetStartTimeCode()), float(stage.GetEndTimeCode()))
    return [line.replace("render preflight:", "render preflight (640x360, 16 spp):", 1)
            for line in render_estimate(stage, codes, (640, 360), 16).lines()]


def default_output(stage: str) -> str:
    """``<stage>_fire.usd`` next to the stage: a binary (crate) layer; ``-o x.usda`` gives text."""
    return str(Path(stage).with_name(Path(stage).stem + "_fire.usd"))


def cmd_simulate(args) -> int:
    from usdfire.sim import simulate_to_layer
    from usdfire.stage.layers import OutputBusy
    from usdfire.stage.problems import StageError

    output = args.output or default_output(args.stage)
    try:
        path, report = simulate_to_layer(args.stage, output, args.sim, progress=not args.quiet,
                                         strict=args.strict, deinstance=args.deinstance,
                                         half=args.half, force=args.force)
    except StageError as exc:
        _print_problems(exc.problems)
        print(f"usdfire simulate: {args.stage} not simulated; nothing written", file=sys.stderr)
        return X.STAGE_ERRORS
    except OutputBusy as exc:
        print(f"usdfire simulate: {exc}; nothing written", file=sys.stderr)
        return X.OUTPUT_BUSY
    except (ValueError, OSError, RuntimeError, ArithmeticError) as exc:
        reason = str(exc).strip() or repr(exc)
        print(f"error: {type(exc).__name__}: {reason}", file=sys.stderr)
        print(f"usdfire simulate: {args.stage} failed ({reason.splitlines()[0]}); nothing written",
              file=sys.stderr)
        from usdfire.finite import NonFiniteOutput

        failed = isinstance(exc, (OSError, RuntimeError, NonFiniteOutput))   # while working, not the input
        return X.FAILED if failed else X.STAGE_ERRORS
    for line in report.lines():
        print(line)
    print(f"wrote {path}")
    return X.OK


def _parse_frames(text: str | None):
    """``--frames``: A:B, A-B, A:B:STEP, A-BxSTEP or A (time codes, fractional allowed);
    argparse's usage error otherwise."""
    from usdfire.frames import parse_frame_range

    if not text:
        return None
    try:
        return parse_frame_range(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _parse_resolution(text: str):
    """``--resolution``: WxH, two positive integers (``960x540``)."""
    w, sep, h = str(text).strip().lower().partition("x")
    try:
        if not sep:
            raise ValueError
        w, h = int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not WxH: expected two integers such as 960x540") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: width and height must be >= 1")
    return w, h


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def cmd_render(args) -> int:
    from usdfire.render_job import render_main

    if not str(args.output).lower().endswith((".png", ".exr")):
        print(f"usdfire render: error: argument -o/--output: {args.output!r} must end in .png or .exr",
              file=sys.stderr)
        return X.USAGE
    return render_main(args.stage, args.output, args.frames, args.spp, args.resolution, args.camera,
                       force_scalar=args.force_scalar, variant=args.variant,
                       scheduler=args.scheduler, overwrite=args.overwrite,
                       alpha=args.alpha, half=args.half, denoise=args.denoise,
                       aov=tuple(x for a in (args.aov or []) for x in a.split(",") if x),
                       motion_blur=args.motion_blur, force=args.force)


def cmd_fit(args) -> int:
    """``usdfire fit``: fit fire:look:* to target images (:mod:`usdfire.fit.command`)."""
    from usdfire.fit.command import fit_main
    from usdfire.frames import frame_codes

    if args.frame is not None and args.frames is not None:
        print("usdfire fit: error: give --frame or --frames, not both", file=sys.stderr)
        return X.USAGE
    if args.frames is not None:
        frames = frame_codes(float(args.frames[0]), float(args.frames[1]))
    else:
        frames = [args.frame] if args.frame is not None else []
    params = [x.strip() for a in (args.params or []) for x in a.split(",") if x.strip()] or None
    return fit_main(args.stage, args.target, args.output, frames, cameras=args.camera, params=params,
                    resolution=args.resolution, spp=args.spp, iterations=args.iterations,
                    mask=args.mask, target_layer=args.target_layer, sim=args.sim, lr=args.lr,
                    progress=not args.quiet)


def cmd_wedge(args) -> int:
    """``usdfire wedge``: simulations (and renders) with FireSimulation attributes varied."""
    from usdfire.farm.cluster import parse_scheduler
    from usdfire.farm.wedge import RenderPlan, run_wedges
    from usdfire.stage.problems import StageError

    try:
        spec = parse_scheduler(args.scheduler) if args.scheduler else None
        plan = None
        if args.render:
            from usdfire.render_job import frame_tasks, make_job

            frames = args.frames
            if frames is None:
                from usdfire.stage.read import open_stage
                end = int(open_stage(args.stage).GetEndTimeCode())
                frames = (end, end)
            if frames[1] < frames[0]:
                raise ValueError(f"--frames {frames[0]:g}:{frames[1]:g}: end before start")
            res = args.resolution
            make_job(args.stage, "check.png", args.spp, res, args.camera)   # bad options fail now

            def make_tasks(stage_path, pattern, frame_list, after, prefix):
                job = make_job(stage_path, pattern, args.spp, res, args.camera)
                return frame_tasks(job, frame_list, after=after, prefix=prefix)

            from usdfire.frames import frame_codes

            plan = RenderPlan(frame_codes(float(frames[0]), float(frames[1]), *frames[2:]), make_tasks,
                              args.sheet_frame)
            if args.sheet_frame is not None and args.sheet_frame not in plan.frames:
                raise ValueError(f"--sheet-frame {args.sheet_frame} is not in --frames {args.frames}")
        results = run_wedges(args.stage, args.vary, args.output, args.sim, spec, plan,
                             progress=not args.quiet)
    except StageError as exc:
        _print_problems(exc.problems)
        print("usdfire wedge: nothing run; nothing written", file=sys.stderr)
        return X.USAGE
    except ValueError as exc:
        print(f"usdfire wedge: {exc}", file=sys.stderr)
        return X.USAGE
    out = Path(args.output)
    for r in results:
        print(f"{r.wedge.name}: {r.status}  ({r.simulate_seconds + r.render_seconds:.1f} s)")
    print(f"wrote {out / 'wedges.csv'}" + (f" and {out / 'wedges.png'}" if args.render else ""))
    n_bad = sum(r.status != "ok" for r in results)
    if n_bad:
        print(f"usdfire wedge: {n_bad} of {len(results)} wedge(s) failed", file=sys.stderr)
        return X.FAILED
    return X.OK


def _add_farm_options(p) -> None:
    p.add_argument("--scheduler", metavar="SPEC",
                   help="run the tasks on Dask: local:N (N worker processes here, TLS with certificates "
                        "made for the run) or tls://host:port (a running scheduler; certificates from the "
                        "Dask configuration, distributed.comm.tls.*); default: in this process")
    g = p.add_argument_group("TLS to a running scheduler (default: the Dask configuration)")
    g.add_argument("--tls-ca-file", metavar="PEM", help="the farm's CA (distributed.comm.tls.ca-file)")
    g.add_argument("--tls-cert", metavar="PEM", help="this client's certificate (distributed.comm.tls.client.cert)")
    g.add_argument("--tls-key", metavar="PEM", help="its private key (distributed.comm.tls.client.key)")
    p.add_argument("--dashboard", metavar="HOST:PORT", nargs="?", const="127.0.0.1:8787",
                   help="local:N only: serve the Dask dashboard there (default with the flag: 127.0.0.1:8787)")


def _farm_config(args):
    """The farm flags as Dask configuration for the command (a no-op context without them)."""
    from contextlib import ExitStack

    stack = ExitStack()
    if hasattr(args, "tls_ca_file"):
        from usdfire.farm.cluster import DASHBOARD_KEY
        from usdfire.farm.secure import flag_config

        stack.enter_context(flag_config(args.tls_ca_file, args.tls_cert, args.tls_key))
        if args.dashboard:
            import dask

            stack.enter_context(dask.config.set({DASHBOARD_KEY: args.dashboard}))
    return stack


def cmd_plugin_path(args) -> int:
    import usdfire

    print(usdfire.PLUGIN_PATH)
    return X.OK


def _add_asset_options(p) -> None:
    """--strict and --deinstance (studio assets: usdfire.stage.validate, usdfire.stage.instancing)."""
    p.add_argument("--strict", action="store_true",
                   help="UsdValidation findings outside the fire setup are errors too")
    p.add_argument("--deinstance", action="store_true",
                   help="fuels inside instanceable prims: author instanceable = false on their "
                        "instance roots in the output layer only")


def build_parser() -> argparse.ArgumentParser:
    import usdfire

    ap = argparse.ArgumentParser(prog="usdfire", description="Fire simulation for USD stages.",
                                 epilog="exit codes: 0 ok, 1 the input has errors, 2 usage, 3 the run "
                                        "failed, 4 the output is busy (another run), 5 the scheduler cannot "
                                        "be used, 130 interrupted")
    ap.add_argument("--version", action="version", version=f"usdfire {usdfire.__version__}")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("check", help="validate a stage's fire setup (exit 1 on errors)")
    p.add_argument("stage")
    p.add_argument("--sim", help="FireSimulation prim path (default: the first one)")
    _add_asset_options(p)
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("info", help="print what would be simulated")
    p.add_argument("stage")
    p.add_argument("--sim")
    p.add_argument("--force", action="store_true",
                   help="read the stage even when the memory estimate exceeds what is available")
    _add_asset_options(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("simulate", help="simulate and write an output layer over the stage")
    p.add_argument("stage")
    p.add_argument("-o", "--output", help="output layer: .usd/.usdc binary, .usda text "
                                          "(default: <stage>_fire.usd)")
    p.add_argument("--sim")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.add_argument("--half", action="store_true", help="store float VDB grids as 16-bit halves")
    p.add_argument("--force", action="store_true",
                   help="run even when the memory estimate exceeds what the machine has available")
    _add_asset_options(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("render", help="render a (simulated) stage with Mitsuba 3")
    p.add_argument("stage")
    p.add_argument("-o", "--output", default="out/frame.####.png", help="image pattern, #### = frame")
    p.add_argument("--frames", type=_parse_frames,
                   help="A:B, A-B or A: time codes, fractional allowed; A:B:STEP or A-BxSTEP "
                        "renders every STEP-th frame (default: the stage's range)")
    p.add_argument("--spp", type=_positive_int, default=16)
    p.add_argument("--resolution", type=_parse_resolution, default="640x360", help="WxH")
    p.add_argument("--camera", help="UsdGeom.Camera prim path (default: the first camera)")
    p.add_argument("--variant", help="Mitsuba variant (default: llvm_ad_rgb or cuda_ad_rgb)")
    p.add_argument("--force-scalar", action="store_true", help="allow scalar_* variants (very slow)")
    _add_farm_options(p)
    p.add_argument("--overwrite", action="store_true",
                   help="render every frame again (default: only frames whose file is missing)")
    p.add_argument("--alpha", action="store_true", help="PNG frames with an alpha channel (EXR always has A)")
    p.add_argument("--half", action="store_true", help="EXR frames as 16-bit half float (default: 32-bit)")
    p.add_argument("--denoise", action="store_true",
                   help="Intel Open Image Denoise on the beauty (box filter; albedo + normal guides)")
    p.add_argument("--aov", action="append", metavar="LAYER",
                   help="extra EXR layer: raw (the beauty before --denoise); repeatable")
    p.add_argument("--motion-blur", type=float, default=0.0, metavar="FRAMES",
                   help="shutter interval in frames, centred on each frame (default 0: off)")
    p.add_argument("--force", action="store_true",
                   help="render even when the memory estimate of a frame exceeds what the machine has available")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("wedge", help="simulate (and render) the stage with FireSimulation attributes varied")
    p.add_argument("stage")
    p.add_argument("--vary", action="append", required=True, metavar="ATTR=v1,v2,...",
                   help="a FireSimulation attribute and its values (repeat for a Cartesian product)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="folder for DIR/<wedge>/, DIR/wedges.csv and DIR/wedges.png")
    p.add_argument("--sim", help="FireSimulation prim path (default: the first one)")
    p.add_argument("--render", action="store_true", help="render each wedge's frames and a contact sheet")
    p.add_argument("--frames", type=_parse_frames,
                   help="A:B, A-B, A:B:STEP, A-BxSTEP or A: time codes to render (default: the stage's last)")
    p.add_argument("--sheet-frame", type=int, help="frame on the contact sheet (default: the last rendered)")
    p.add_argument("--spp", type=_positive_int, default=16)
    p.add_argument("--resolution", type=_parse_resolution, default="480x270", help="WxH")
    p.add_argument("--camera", help="UsdGeom.Camera prim path (default: the first camera)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _add_farm_options(p)
    p.set_defaults(func=cmd_wedge)

    p = sub.add_parser("fit", help="fit fire:look:* to target images (differentiable rendering); "
                                   "writes a layer over the stage")
    p.add_argument("stage")
    p.add_argument("--target", action="append", required=True, metavar="IMAGE",
                   help="linear EXR (its fire layer, else its beauty) or sRGB PNG; repeat for several "
                        "frames/cameras, or one path with #### for the frame")
    p.add_argument("--frame", type=float, help="time code of the target")
    p.add_argument("--frames", type=_parse_frames, help="A:B: fit several frames at once (one target each)")
    p.add_argument("-o", "--output", required=True, metavar="LOOK.usda", help="the fitted layer to write")
    p.add_argument("--params", action="append", metavar="NAME[,NAME...]",
                   help="look attributes to fit (default: fire:look:intensity,fire:look:layerColors; "
                        "also fire:look:exposure, and fire:look:layerThresholds through smoothed layers, "
                        "several times slower)")
    p.add_argument("--camera", action="append", help="UsdGeom.Camera prim path (repeatable; default: the first camera)")
    p.add_argument("--resolution", type=_parse_resolution, default=None,
                   help="WxH of the fit's renders (default: the target's size; the target is resampled)")
    p.add_argument("--spp", type=_positive_int, default=8, help="samples per pixel per iteration")
    p.add_argument("--iterations", type=_positive_int, default=100)
    p.add_argument("--lr", type=float, default=0.08, help="Adam learning rate of the log-parameters")
    p.add_argument("--mask", metavar="IMAGE", help="weights in [0, 1] (first channel): fit only there")
    p.add_argument("--target-layer", choices=("fire", "beauty"),
                   help="what the targets hold (default: an EXR's fire layer when present, else beauty)")
    p.add_argument("--sim", help="FireSimulation prim path (default: the first one)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser("plugin-path", help="print the folder to put on PXR_PLUGINPATH_NAME")
    p.set_defaults(func=cmd_plugin_path)
    for name, p in sub.choices.items():
        if name != "plugin-path":
            p.add_argument("-v", "--verbose", action="store_true",
                           help="list every USD warning and error (default: one line per kind)")
    return ap


def main(argv: list[str] | None = None) -> int:
    from usdfire.console import one_line_warnings
    from usdfire.farm.secure import SchedulerRefused
    from usdfire.stage import diagnostics

    args = build_parser().parse_args(argv)        # usage errors: exit 2 (SystemExit)
    with one_line_warnings(), diagnostics.capture():
        try:
            with _farm_config(args):
                return int(args.func(args))
        except SchedulerRefused as exc:
            print(f"usdfire {args.command}: --scheduler {exc}; nothing run, nothing written",
                  file=sys.stderr)
            return X.SCHEDULER
        except KeyboardInterrupt:
            print("usdfire: interrupted; nothing written", file=sys.stderr)
            return X.INTERRUPTED
        finally:      # USD's own diagnostics, once per kind (check lists them with its findings)
            for line in diagnostics.report_lines(diagnostics.drain(), getattr(args, "verbose", False)):
                print(line, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
