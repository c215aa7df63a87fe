"""``usdfire fit`` benchmark: seconds per fit iteration at 96×64 and the whole fit's wall time.

Rows:

* ``fit_iteration`` one Adam iteration of the recovery case of
  ``tests/fit`` (7 flames, 96×64, 8 spp): the basis march of one target plus
  the AD assembly, loss, backward and step; median of the iterations after the
  first (which compiles the kernels), as iterations/s.
* ``fit_command``   ``usdfire fit`` end to end in this process at 96×64
  (120 iterations, 8 spp; 40 with ``--quick``): stage read, field bake,
  the iterations, the output layer, the loss curve and the triptych.

Run: ``.venv/bin/python -m bench.bench_fit [--quick]``.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import peak_memory_mb as _peak_mb

RES = (96, 64)


def run(quick: bool = False) -> list[dict]:
    tests = Path(__file__).resolve().parent.parent / "tests"
    sys.path[:0] = [str(tests / "fit"), str(tests)]     # fit_scene and the usd_helpers it uses
    from fit_scene import write_look_layer, write_scene     # the fit tests' scene

    from usdfire.cli import main
    from usdfire.render.optimise import Target, fit_look
    from usdfire.fit.frames import fit_frame
    from usdfire.render.fit_targets import load_target
    from usdfire.stage.query import open_stage

    iters = 40 if quick else 120
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_fit.") as d:
        scene = write_scene(Path(d) / "scene.usda")
        look = write_look_layer(scene, Path(d) / "look.usda")
        w, h = RES
        assert main(["render", look, "--frames", "1:1", "-o", str(Path(d) / "t.####.exr"),
                     "--resolution", f"{w}x{h}", "--spp", "64"]) == 0
        target = str(Path(d) / "t.0001.exr")
        ff = fit_frame(open_stage(scene), 1.0, RES)
        img, layer = load_target(target, RES)
        stamps = []
        fit_look([Target(ff.basis, img, None, layer)], ff.look, iterations=12, spp=8,
                 progress=lambda i, loss: stamps.append(time.perf_counter()))
        per_it = float(np.median(np.diff(stamps)))
        rows.append({"kernel": "fit_iteration", "size": f"7 flames, {w}x{h}x8spp, 1 target",
                     "throughput": 1.0 / per_it, "unit": "iterations/s", "seconds": per_it,
                     "peak_mem_mb": _peak_mb(), "bound_fraction": None,
                     "notes": "basis march + AD assembly + backward + Adam step"})
        t0 = time.perf_counter()
        rc = main(["fit", scene, "--target", target, "--frame", "1", "-o", str(Path(d) / "fit.usda"),
                   "--resolution", f"{w}x{h}", "--spp", "8", "--iterations", str(iters), "-q"])
        wall = time.perf_counter() - t0
        assert rc == 0
        rows.append({"kernel": "fit_command", "size": f"7 flames, {w}x{h}x8spp, {iters} iterations",
                     "throughput": iters / wall, "unit": "iterations/s", "seconds": wall,
                     "peak_mem_mb": _peak_mb(), "bound_fraction": None,
                     "notes": "usdfire fit end to end: read, bake, fit, layer, loss curve, triptych"})
    return rows


if __name__ == "__main__":
    for r in run(quick="--quick" in sys.argv):
        print(f"{r['kernel']:14s} {r['size']:40s} {r['seconds']:.3f} s  {r['throughput']:.2f} {r['unit']}")
