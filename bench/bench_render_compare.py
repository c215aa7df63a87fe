"""``render_frame`` (960×540, 64 spp, 200 flames) before and after, in one run,
interleaved (the machine is noisy): what each change to the march bought.

    .venv/bin/python -m bench.bench_render_compare [--base /tmp/base-worktree] [--reps 3] [--quick]
        [--variants base,skip_empty]    # a subset, e.g. the before/after pair alone

Variants, all in this process except ``base``:

* ``base``: the code of another checkout (``--base``, e.g. a ``git worktree``
  of the commit before the change), run in a subprocess with that checkout
  first on ``PYTHONPATH`` and the same interpreter, its ``render/`` loaded as
  ``usdfire.render`` (else the editable install's would be measured);
* ``march_every_step``: this code with ``skip_empty`` off (the old march:
  every step of the field's whole bounding box);
* ``occupied_box``: only the box of occupied cells is marched, but every
  step inside it is evaluated (the occupancy lookup says "live" everywhere);
* ``skip_empty``: the default, the occupied box plus jumps over empty cells;
* ``skip_empty_1shadow``: the default with 1 shadow ray per surface hit
  instead of 4 (what the shadow rays cost; not the default, it changes noise).

Each row is samples/s (camera samples, 960·540·64 per render) of ``mi.render``
after a warm-up render; the ratio column is to ``base`` (or to
``march_every_step`` without ``--base``) measured in the same repetition.
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time

_BASE_SNIPPET = r"""
import importlib.util, json, os, sys, time
# the checkout's render/ as usdfire.render: PYTHONPATH alone finds its usdfire/, but
# usdfire.render (package-dir render/) would come from this interpreter's editable install
import usdfire
here = os.path.abspath("render")
spec = importlib.util.spec_from_file_location(
    "usdfire.render", os.path.join(here, "__init__.py"), submodule_search_locations=[here])
sys.modules["usdfire.render"] = usdfire.render = importlib.util.module_from_spec(spec)
spec.loader.exec_module(usdfire.render)
import usdfire.render.integrator
assert usdfire.render.integrator.__file__.startswith(os.getcwd()), usdfire.render.integrator.__file__
from bench.bench_render import _setup, _timed_render
res, spp = %(res)r, %(spp)d
scene, integ, baked, ts, tb = _setup(200, res, spp)
_timed_render(scene, integ, min(spp, 16))
sec = _timed_render(scene, integ, spp)
print("RESULT", json.dumps({"seconds": sec}))
"""


def _base_seconds(base: str, res, spp) -> float:
    import os
    env = dict(os.environ, PYTHONPATH=base)
    out = subprocess.run([sys.executable, "-c", _BASE_SNIPPET % {"res": tuple(res), "spp": spp}],
                         cwd=base, env=env, capture_output=True, text=True, check=True).stdout
    line = next(l for l in out.splitlines() if l.startswith("RESULT"))
    return float(json.loads(line.split(" ", 1)[1])["seconds"])


def _variants(res, spp):
    import mitsuba as mi
    from bench.bench_render import _setup

    scene, integ, baked, _, _ = _setup(200, res, spp)
    look, ref = integ.look, integ.ref_length

    def mk(**props):
        it = mi.load_dict({"type": "layered_flames", **props})
        it.set_frame(baked, look, (), ref)
        return it

    occ_box = mk()
    occ_box._occ_buffer = mi.Float([1.0] * len(occ_box.occupancy.flat()))   # never jump
    return scene, {"march_every_step": mk(skip_empty=False), "occupied_box": occ_box,
                   "skip_empty": mk(), "skip_empty_1shadow": mk(emitter_samples=1)}


def _steps(scene, integ, spp):
    """(planned steps/ray of the whole-box march, evaluated samples/ray, loop iterations/ray)."""
    import drjit as dr
    from bench.bench_render import _timed_render
    from usdfire.render.integrator import StepCounts

    integ.step_counts = counts = StepCounts()
    _timed_render(scene, integ, spp)
    rays = dr.width(counts.planned)
    planned = float(dr.sum(counts.planned)[0]) / rays
    taken = iters = planned
    if counts.taken is not None and integ.skip_empty:
        taken = float(dr.sum(counts.taken)[0]) / rays
        iters = float(dr.sum(counts.iterations)[0]) / rays
    integ.step_counts = None
    return planned, taken, iters


def run(quick: bool = False, base: str | None = None) -> list[dict]:
    """The ``python -m bench`` entry: a before/after comparison needs ``--base``, which
    the harness does not give, so there it is one row skipped by design (not a failure);
    with ``base`` the comparison's rows, each variant's samples/s as a standard row."""
    from bench.common import by_design_skip
    if base is None:
        return [by_design_skip("render_frame before/after", "needs --base <checkout>; run "
                               "`python -m bench.bench_render_compare --base DIR` by hand")]
    rows = []
    for r in compare(base, quick=quick):
        sec = statistics.median(r["seconds"])
        rows.append({"kernel": f"render_frame {r['variant']}", "size": r["size"],
                     "throughput": r["samples_per_s_median"] / 1e6, "unit": "Msample/s",
                     "seconds": sec, "notes": "median of interleaved repetitions"})
    return rows


def compare(base: str | None = None, reps: int = 3, quick: bool = False,
            only: list[str] | None = None) -> list[dict]:
    """Every variant (and ``base``) rendered in interleaved repetitions; one dict per variant."""
    from usdfire.render.scene import ensure_variant
    from bench.bench_render import _timed_render

    ensure_variant()
    res, spp = ((320, 180), 16) if quick else ((960, 540), 64)
    scene, integs = _variants(res, spp)
    if only:
        integs = {k: v for k, v in integs.items() if k in only}
        base = base if "base" in only else None
    for it in integs.values():
        _timed_render(scene, it, min(spp, 16))          # warm-up (compile)
    secs: dict[str, list[float]] = {k: [] for k in (["base"] if base else []) + list(integs)}
    for _ in range(reps):                                # interleaved repetitions
        if base:
            secs["base"].append(_base_seconds(base, res, spp))
        for k, it in integs.items():
            secs[k].append(_timed_render(scene, it, spp))
    ref_key = "base" if base else next(iter(secs))
    n = res[0] * res[1] * spp
    rows = []
    for k, s in secs.items():
        ratios = [r / x for r, x in zip(secs[ref_key], s)]
        row = {"variant": k, "size": f"200 flames, {res[0]}x{res[1]}x{spp}spp",
               "samples_per_s_median": n / statistics.median(s), "seconds": s,
               f"speedup_vs_{ref_key}_per_rep": ratios}
        if k in integs:
            row["planned_steps_per_ray"], row["evaluated_per_ray"], row["iterations_per_ray"] = \
                _steps(scene, integs[k], min(spp, 4))
        rows.append(row)
    return rows


if __name__ == "__main__":
    args = sys.argv[1:]
    base = args[args.index("--base") + 1] if "--base" in args else None
    reps = int(args[args.index("--reps") + 1]) if "--reps" in args else 3
    t = time.perf_counter()
    only = args[args.index("--variants") + 1].split(",") if "--variants" in args else None
    for r in compare(base, reps, quick="--quick" in args, only=only):
        print(json.dumps(r))
    print(f"# total {time.perf_counter() - t:.0f} s", flush=True)
