"""``usdfire`` command line: check / info / simulate / render / plugin-path.

Thin ``main() -> int`` over library code. Bad input exits 1 with one line per
problem naming the prim and attribute; nothing is written on failure.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _print_problems(problems, stream=None) -> None:
    for p in problems:
        print(str(p), file=stream or sys.stderr)


def cmd_check(args) -> int:
    from usdfire.stage.read import open_stage
    from usdfire.stage.validate import StageError, check, errors

    try:
        stage = open_stage(args.stage)
    except StageError as exc:
        _print_problems(exc.problems)
        return 1
    problems = check(stage, args.sim)
    _print_problems(problems, sys.stdout)
    n_err = len(errors(problems))
    print(f"{args.stage}: {n_err} error(s), {len(problems) - n_err} warning(s)")
    return 1 if n_err else 0


def describe(inputs) -> list[str]:
    """Human-readable summary of what would be simulated."""
    s, st = inputs.settings, inputs.stage
    mpu = st.meters_per_unit
    lines = [f"stage: {st.path}  upAxis={st.up_axis} metersPerUnit={mpu:g} "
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
    for f in inputs.fuels:
        lo, hi = f.points.min(0), f.points.max(0)
        lines.append(f"surface fuel {f.path}: {f.vertex_count} vertices, {len(f.faces)} triangles, "
                     f"density {f.density.min():g}..{f.density.max():g}, burn {f.burn_duration:g} s, "
                     f"{'combustible' if f.combustible else 'NON-combustible'}, bounds "
                     f"{lo.round(3).tolist()}..{hi.round(3).tolist()}")
    for v in inputs.volumes:
        lines.append(f"volume fuel {v.path}: grid {v.density.shape}, voxel {v.voxel_size.round(4).tolist()}, "
                     f"isovalue {v.isovalue:g}, {'combustible' if v.combustible else 'NON-combustible'}")
    for ig in inputs.ignitions:
        lines.append(f"ignition {ig.path} -> {ig.target}: {len(ig.points)} seed(s) at t={ig.time:g} s, "
                     f"projected {ig.surface_points.round(3).tolist()}")
    for w in inputs.winds:
        lines.append(f"wind {w.path}: {w.type} dir={w.direction.round(3).tolist()} "
                     f"speed(t)={(w.speed_values * mpu).round(3).tolist()} m/s")
    return lines


def cmd_info(args) -> int:
    from usdfire.stage.read import read_with_estimate
    from usdfire.stage.validate import StageError

    try:
        inputs, estimate = read_with_estimate(args.stage, args.sim, force=getattr(args, "force", False))
    except StageError as exc:
        _print_problems(exc.problems)
        return 1
    print("\n".join(describe(inputs) + estimate.lines()))
    return 0


def cmd_simulate(args) -> int:
    from usdfire.sim import simulate_to_layer
    from usdfire.stage.validate import StageError

    output = args.output or str(Path(args.stage).with_name(Path(args.stage).stem + "_fire.usda"))
    try:
        path, report = simulate_to_layer(args.stage, output, args.sim, progress=not args.quiet,
                                         force=getattr(args, "force", False))
    except StageError as exc:
        _print_problems(exc.problems)
        print(f"usdfire simulate: {args.stage} not simulated; nothing written", file=sys.stderr)
        return 1
    except (ValueError, OSError, RuntimeError, ArithmeticError) as exc:
        reason = str(exc).strip() or repr(exc)
        print(f"error: {type(exc).__name__}: {reason}", file=sys.stderr)
        print(f"usdfire simulate: {args.stage} failed ({reason.splitlines()[0]}); nothing written",
              file=sys.stderr)
        return 1
    for line in report.lines():
        print(line)
    print(f"wrote {path}")
    return 0


def _parse_frames(text: str | None):
    if not text:
        return None
    a, _, b = text.partition(":")
    return int(a), int(b or a)


def _parse_resolution(text: str):
    w, _, h = text.lower().partition("x")
    return int(w), int(h)


def cmd_render(args) -> int:
    from render.cli import render_main

    return render_main(args.stage, args.output, _parse_frames(args.frames), args.spp,
                       _parse_resolution(args.resolution), args.camera,
                       force_scalar=args.force_scalar, variant=args.variant)


def cmd_plugin_path(args) -> int:
    import usdfire

    print(usdfire.PLUGIN_PATH)
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="usdfire", description="Fire simulation for USD stages.")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("check", help="validate a stage's fire setup (exit 1 on errors)")
    p.add_argument("stage")
    p.add_argument("--sim", help="FireSimulation prim path (default: the first one)")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("info", help="print what would be simulated")
    p.add_argument("stage")
    p.add_argument("--sim")
    p.add_argument("--force", action="store_true",
                   help="read the stage even when the memory estimate exceeds what is available")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("simulate", help="simulate and write an output layer over the stage")
    p.add_argument("stage")
    p.add_argument("-o", "--output", help="output layer (default: <stage>_fire.usda)")
    p.add_argument("--sim")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.add_argument("--force", action="store_true",
                   help="run even when the memory estimate exceeds what the machine has available")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("render", help="render a (simulated) stage with Mitsuba 3")
    p.add_argument("stage")
    p.add_argument("-o", "--output", default="out/frame.####.png", help="image pattern, #### = frame")
    p.add_argument("--frames", help="A:B time codes (default: the stage's range)")
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--resolution", default="640x360", help="WxH")
    p.add_argument("--camera", help="UsdGeom.Camera prim path (default: the first camera)")
    p.add_argument("--variant", help="Mitsuba variant (default: llvm_ad_rgb or cuda_ad_rgb)")
    p.add_argument("--force-scalar", action="store_true", help="allow scalar_* variants (very slow)")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("plugin-path", help="print the folder to put on PXR_PLUGINPATH_NAME")
    p.set_defaults(func=cmd_plugin_path)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
