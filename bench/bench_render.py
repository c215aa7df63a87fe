"""Render benchmarks: ray-march throughput for a 200-flame frame and a
960×540, 64 spp render time (burning sphere, 200 synthetic flames), with the
defaults, with one emitter sample per hit more, and with Mitsuba's own film
splat instead of the per-pixel film (render/film_accumulate.py).

    .venv/bin/python -m bench.bench_render          # full
    .venv/bin/python -m bench.bench_render --quick

Throughput counts planned march steps (rays × steps, before early
termination on opacity) per second of ``mi.render`` wall time, after a
warm-up render at the same size (so kernels are compiled/cached).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from bench.common import measure_triad_gbs, peak_memory_mb as _peak_mb


def _setup(n_flames, res, spp):
    import mitsuba as mi

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "render"))
    import demo_stages as ds      # the render tests' synthetic stages
    from usdfire.render.field import bake
    from usdfire.render.frame import field_params, reference_length
    from usdfire.render_stage import build_scene

    st = ds.burning_sphere_stage(n_flames=n_flames, flame_length=0.3)
    t = time.perf_counter()
    fs = build_scene(st, 1.0, res)
    fs.scene_dict["sensor"]["sampler"]["sample_count"] = spp
    scene = mi.load_dict(fs.scene_dict)
    t_scene = time.perf_counter() - t
    t = time.perf_counter()
    baked = bake(fs.flames, field_params(fs.look))
    t_bake = time.perf_counter() - t
    integ = mi.load_dict({"type": "layered_flames"})
    integ.set_frame(baked, fs.look, (), reference_length(fs, baked))
    return scene, integ, baked, t_scene, t_bake


def _timed_render(scene, integ, spp):
    import mitsuba as mi
    import drjit as dr

    t = time.perf_counter()
    img = mi.render(scene, integrator=integ, spp=spp)
    dr.eval(img); dr.sync_thread()
    return time.perf_counter() - t


def run(quick: bool = False) -> list[dict]:
    from usdfire.render.scene import ensure_variant
    import drjit as dr

    ensure_variant()
    from usdfire.render.integrator import StepCounts

    rows = []
    bw = measure_triad_gbs(16 * 1024 * 1024 if quick else 64 * 1024 * 1024)
    rows.append({"kernel": "triad", "size": "64M f32" if not quick else "16M f32",
                 "throughput": bw, "unit": "GB/s", "seconds": 0.0, "peak_mem_mb": _peak_mb(),
                 "bound_fraction": 1.0, "notes": "a = b + s*c, Dr.Jit LLVM"})
    # 1) march throughput, 200 flames
    res, spp = ((240, 135), 4) if quick else ((480, 270), 8)
    scene, integ, baked, t_scene, t_bake = _setup(200, res, spp)
    rows.append({"kernel": "field_bake", "size": f"200 flames, grid {baked.shape}",
                 "throughput": baked.pairs / t_bake, "unit": "voxel-skeleton pairs/s",
                 "seconds": t_bake, "peak_mem_mb": _peak_mb(), "bound_fraction": None,
                 "notes": f"{baked.pairs} pairs, voxel {baked.voxel:.4f}; scene translation {t_scene:.2f}s"})
    _timed_render(scene, integ, spp)                     # warm-up
    integ.step_counts = counts = StepCounts()
    sec = _timed_render(scene, integ, spp)
    steps = float(dr.sum(counts.planned)[0]) if counts.planned is not None else 0.0
    integ.step_counts = None
    rays = res[0] * res[1] * spp
    rows.append({"kernel": "ray_march", "size": f"200 flames, {res[0]}x{res[1]}x{spp}spp",
                 "throughput": steps / sec, "unit": "ray-steps/s", "seconds": sec,
                 "peak_mem_mb": _peak_mb(), "bound_fraction": None,
                 "notes": f"{rays} rays, {steps / rays:.1f} planned steps/ray; includes surface "
                          f"shading ({integ.emitter_samples} shadow rays/hit)"})
    # 2) 960x540, 64 spp; 3) the same frame with one emitter sample per hit more than
    #    the default: the trade of the shading's cost against its noise
    #    (integrator.EMITTER_SAMPLES); 4) with Mitsuba's film splat: what the per-pixel
    #    film saves
    import mitsuba as mi
    res, spp = ((320, 180), 16) if quick else ((960, 540), 64)
    scene, integ, baked, t_scene, t_bake = _setup(200, res, spp)
    more = integ.emitter_samples + 1
    variants = {f"render_frame_{more}_emitter_samples": (
                    {"emitter_samples": more}, "the lighting's noise 12-13 % lower (RMSE at equal spp)"),
                "render_frame_mitsuba_film": (
                    {"pixel_film": False}, "Mitsuba's per-sample splat into the Gaussian's 5x5 "
                                           "pixels; the same image to float round-off")}
    runs = [("render_frame", integ, "")]
    for kernel, (props, what) in variants.items():
        alt = mi.load_dict({"type": "layered_flames", **props})
        alt.set_frame(baked, integ.look, (), integ.ref_length)
        runs.append((kernel, alt, what))
    # interleaved rounds (the machine's speed drifts within a minute): medians, and each
    # variant's median per-round ratio to the default
    rounds = 1 if quick else 3
    for _, it, _ in runs:
        _timed_render(scene, it, min(spp, 16))           # warm-up (kernels compiled)
    secs = {kernel: [] for kernel, _, _ in runs}
    for _ in range(rounds):
        for kernel, it, _ in runs:
            secs[kernel].append(_timed_render(scene, it, spp))
    base = np.array(secs["render_frame"])
    for kernel, it, what in runs:
        sec = float(np.median(secs[kernel]))
        ratio = float(np.median(base / np.array(secs[kernel])))
        notes = (f"render only, median of {rounds} rounds interleaved with the variants below; "
                 f"bake {t_bake:.2f}s + scene {t_scene:.2f}s extra; {it.emitter_samples} emitter "
                 f"samples/hit" if it is integ else
                 f"{ratio:.2f}x the default's speed (median per-round ratio, {rounds} rounds); {what}")
        rows.append({"kernel": kernel, "size": f"200 flames, {res[0]}x{res[1]}x{spp}spp",
                     "throughput": res[0] * res[1] * spp / sec, "unit": "samples/s", "seconds": sec,
                     "peak_mem_mb": _peak_mb(), "bound_fraction": None, "notes": notes})
    return rows


if __name__ == "__main__":
    for r in run(quick="--quick" in sys.argv):
        print(r)
