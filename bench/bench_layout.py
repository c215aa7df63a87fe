"""Layout-scale rendering: instanced vs expanded, and what a frame sequence pays per frame.

    .venv/bin/python -m bench.bench_layout          # full
    .venv/bin/python -m bench.bench_layout --quick

* ``layout_expanded`` / ``layout_instanced``: the same composed layout
  (``tests/render/layout_stage.py``: N referenced copies of a 20 k-triangle
  subdivided prop, one de-instanced and burning) rendered with every copy
  expanded (``read_frame(expand_instances=True)``, what the renderer did
  before) and as Mitsuba instances; wall time of read + translate + render
  and peak RSS of a fresh process each (so one case's memory cannot hide
  another's). The expanded case uses a small N: it grows by ~40 MB a copy
  (300 copies passed 12 GB before being stopped).
* ``layout_target``: 500 instanced copies at 320×180, the issue's target
  (peak under 4 GB).
* ``sequence_12_vs_1``: ``usdfire render`` of 12 tiny frames against 1 frame
  of the same stage, each in a fresh process; the ratio and the per-frame
  cost (t12 − t1) / 11 show that the fixed cost (imports, JIT, stage open,
  preflight) is paid once (two interleaved rounds, the faster of each).
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TESTS = ROOT / "tests" / "render"

_LAYOUT = r"""
import json, resource, sys, time, warnings
sys.path.insert(0, {tests!r})
warnings.simplefilter("ignore")
t0 = time.perf_counter()
import mitsuba as mi
from usdfire.stage.query import open_stage
from usdfire.stage.render_read import read_frame
from usdfire.render.scene import scene_from_frame, ensure_variant
from usdfire.render.field import bake
from usdfire.render.frame import field_params, reference_length, set_flame_light_power
import usdfire.render.integrator  # noqa: F401
ensure_variant()
st = open_stage({path!r})
t = time.perf_counter()
fr = read_frame(st, 1.0, expand_instances={expand})
fs = scene_from_frame(fr, ({w}, {h}))
fs.scene_dict["sensor"]["sampler"]["sample_count"] = {spp}
baked = bake(fs.flames, field_params(fs.look))
integ = mi.load_dict({{"type": "layered_flames"}})
ref = reference_length(fs, baked)
set_flame_light_power(fs, baked, integ, ref)
scene = mi.load_dict(fs.scene_dict)
integ.set_frame(baked, fs.look, (), ref)
t_build = time.perf_counter() - t
img = mi.render(scene, integrator=integ, spp={spp})
import numpy as np
mean = float(np.array(img).mean())
t_all = time.perf_counter() - t
print(json.dumps({{"build_s": t_build, "seconds": t_all, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "mean": mean, "shapes": len(scene.shapes())}}))
"""


def _run_layout(path: Path, expand: bool, w: int, h: int, spp: int) -> dict:
    code = _LAYOUT.format(tests=str(TESTS), path=str(path), expand=expand, w=w, h=h, spp=spp)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def _sequence_stage(path: Path, frames: int) -> Path:
    sys.path.insert(0, str(TESTS))
    import demo_stages as ds

    st = ds.candle_stage()
    st.SetEndTimeCode(frames)
    st.GetRootLayer().Export(str(path))
    return path


def _render_cli(stage: Path, out: Path, frames: str) -> float:
    t = time.perf_counter()
    cli = "import sys; from usdfire.cli import main; sys.exit(main(sys.argv[1:]))"
    r = subprocess.run([sys.executable, "-c", cli, "render", str(stage), "-o", str(out / "f.####.png"),
                        "--frames", frames, "--spp", "1", "--resolution", "32x18", "--overwrite"],
                       capture_output=True, text=True, timeout=1800)
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-3000:])
    return time.perf_counter() - t


def run(quick: bool = False) -> list[dict]:
    sys.path.insert(0, str(TESTS))
    import layout_stage as ls

    rows = []
    n = 24 if quick else 60
    w, h, spp = (160, 90, 1) if quick else (320, 180, 4)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = ls.write_layout(tmp / "small", n=n, subdiv=3)
        before = _run_layout(path, True, w, h, spp)
        after = _run_layout(path, False, w, h, spp)
        for name, r in (("layout_expanded", before), ("layout_instanced", after)):
            rows.append({"kernel": name, "size": f"{n} copies x 20480 tris, {w}x{h}x{spp}spp",
                         "throughput": 1.0 / r["seconds"], "unit": "frames/s", "seconds": r["seconds"],
                         "peak_mem_mb": r["peak_mb"], "bound_fraction": None,
                         "notes": f"build {r['build_s']:.2f}s, {r['shapes']} shapes; "
                                  f"instanced/expanded: time x{after['seconds'] / before['seconds']:.2f}, "
                                  f"peak x{after['peak_mb'] / before['peak_mb']:.2f}"})
        big = ls.write_layout(tmp / "big", n=500, subdiv=3)
        tw, th, tspp = (320, 180, 1) if quick else (320, 180, 4)
        r = _run_layout(big, False, tw, th, tspp)
        rows.append({"kernel": "layout_target", "size": f"500 copies x 20480 tris, {tw}x{th}x{tspp}spp",
                     "throughput": 1.0 / r["seconds"], "unit": "frames/s", "seconds": r["seconds"],
                     "peak_mem_mb": r["peak_mb"], "bound_fraction": None,
                     "notes": f"target: peak < 4096 MB ({'met' if r['peak_mb'] < 4096 else 'MISSED'}); "
                              f"build {r['build_s']:.2f}s"})
        stage = _sequence_stage(tmp / "seq.usda", 12)
        out = tmp / "frames"
        t1s, t12s = [], []
        for _ in range(2):                 # interleaved rounds, the faster of each: a shared machine
            t1s.append(_render_cli(stage, out, "1:1"))
            t12s.append(_render_cli(stage, out, "1:12"))
        t1, t12 = min(t1s), min(t12s)
        rows.append({"kernel": "sequence_12_vs_1", "size": "candle, 32x18x1spp",
                     "throughput": t12 / t1, "unit": "t12/t1", "seconds": t12, "peak_mem_mb": None,
                     "bound_fraction": None,
                     "notes": f"1 frame {t1:.2f}s, 12 frames {t12:.2f}s, per extra frame "
                              f"{(t12 - t1) / 11:.3f}s (fresh process each, usdfire render)"})
    return rows


if __name__ == "__main__":
    for r in run(quick="--quick" in sys.argv):
        print(r)
