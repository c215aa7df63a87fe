"""Benchmark: a skinned fuel against the same fuel static (fronts + flames, frames/s).

The bending arm of ``tests/moving_scenes.py`` (a UsdSkel two-joint tube, ~20k
triangles), simulated twice per round in one run, interleaved: once unbound
(static, rest pose) and once skinned (posed by UsdSkel at every sub-step,
fronts walked as (face, barycentric) points, flames rooted on the pose with
skeletons in the air relative to the moving roots). Reading the stage
(including sampling the skinned pose) is outside the timed block; the timed
block is the surface fronts and the flames over every frame, into a
:class:`usdfire.model.MemorySink`. Target: skinned <= 1.5 x static
(ratio of medians over the rounds).

The spread's wind and slope factors are set to 0 in both runs: on the skinned
arm the air relative to the moving surface and the changing slope make a
different (here larger) fire, which is physics, not the cost of posing; with
them off both runs burn the same fire on the start pose and the ratio is what
moving costs.

Run: ``.venv/bin/python -m bench.bench_moving`` (``--quick``: 8 frames, 1 round).
"""
from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from bench.common import peak_memory_mb as _peak_mb

#: edge length (m) and sections of the arm mesh: 19,680 triangles
EDGE, SECTIONS = 0.07, 40
TARGET_RATIO = 1.5


def _inputs(folder: Path, skinned: bool, frames: int):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    import moving_scenes as ms
    from usdfire.stage.read import read

    path = ms.arm(folder / ("arm_skinned.usda" if skinned else "arm_static.usda"), frames=frames,
                  edge=EDGE, skinned=skinned, sections=SECTIONS)
    inputs = read(str(path))
    inputs.settings.spread_wind_factor = inputs.settings.spread_slope_factor = 0.0
    return inputs


def _simulate(inputs) -> tuple[float, float]:
    """(fronts seconds, flames seconds) of one run into a MemorySink."""
    from usdfire import solver_params as P
    from usdfire.flames.pipeline import simulate as flames
    from usdfire.model import MemorySink
    from usdfire.surface.pipeline import simulate as surface

    sink = MemorySink()
    t = time.perf_counter()
    res = surface(inputs, P.surface_params(inputs.settings, inputs.stage.meters_per_unit), sink)
    t1 = time.perf_counter()
    flames(inputs, P.flames_params(inputs.settings), sink, res)
    return t1 - t, time.perf_counter() - t1


def run(quick: bool = False) -> list[dict]:
    frames, rounds = (8, 1) if quick else (24, 3)
    with tempfile.TemporaryDirectory() as tmp:
        static = _inputs(Path(tmp), False, frames)
        skinned = _inputs(Path(tmp), True, frames)
        tris = len(skinned.fuels[0].faces)
        _simulate(static)                   # warm-up (imports, Dr.Jit kernels)
        ts, tk = [], []
        for _ in range(rounds):
            ts.append(_simulate(static))
            tk.append(_simulate(skinned))
    s, k = statistics.median(map(sum, ts)), statistics.median(map(sum, tk))
    fr = statistics.median(b[0] for b in tk) / statistics.median(a[0] for a in ts)
    fl = statistics.median(b[1] for b in tk) / statistics.median(a[1] for a in ts)
    ratio = k / s
    # the static arm's flames keep out of it by a distance-grid collider; the skinned
    # arm's flames do not (a moving fuel is left out of the one-pose collider)
    note = (f"skinned / static = {ratio:.2f} (target <= {TARGET_RATIO}; fronts {fr:.2f}, "
            f"flames {fl:.2f}, the static flames pay for collision); static {frames / s:.2f} "
            f"frames/s; median of {rounds} interleaved rounds")
    return [dict(kernel="moving.skinned_vs_static", size=f"{tris} triangles x {frames} frames",
                 throughput=frames / k, unit="frames/s", seconds=k, peak_mem_mb=_peak_mb(),
                 bound_fraction=None, notes=note)]


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(row)
