"""``python -m bench [--quick] [--only NAME] [--out bench/out]``: every benchmark, one table.

Order: the machine bound (fused triad, :mod:`bench.common`), then every
``bench/bench_*.py``, then every ``bench/peers_*.py`` (peer tools side by side
and the scaling tables). Each module runs in its own subprocess, so its peak
memory is its own and a crash, hang or missing dependency becomes a *failed
row* instead of ending the run. The triad measured here is passed to every
subprocess (``USDFIRE_BENCH_TRIAD_GBS``) so all fractions use the same bound.

Writes ``<out>/results.json`` (and ``results_<backend>.json``) and
``<out>/results.md``; when a results file of the other backend (cuda / llvm)
is already in ``<out>``, the table gets its GPU (or CPU) column from it.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
REPO = BENCH_DIR.parent

#: per-module wall-clock limit, seconds (also capped by the remaining --budget)
MODULE_LIMIT = {"quick": 150.0, "full": 260.0}
#: full-mode limits of the modules whose largest cases need more (the 256³ smoke
#: step against Taichi, the 256³ and 1M-triangle scaling rows)
FULL_MODULE_LIMIT = {"bench.peers_fluid": 540.0, "bench.peers_scaling": 360.0}
DEFAULT_BUDGET = {"quick": 240.0, "full": 1800.0}


def module_limit(module: str, mode: str) -> float:
    """The wall-clock limit of ``module`` in ``mode`` ("quick" or "full"), seconds."""
    if mode == "full":
        return FULL_MODULE_LIMIT.get(module, MODULE_LIMIT[mode])
    return MODULE_LIMIT[mode]


# --------------------------------------------------------------------------- discovery
def discover(only: str | None = None) -> list[str]:
    """Module names ``bench.bench_*`` then ``bench.peers_*`` (sorted), filtered by ``only``."""
    names = [p.stem for p in sorted(BENCH_DIR.glob("bench_*.py"))]
    names += [p.stem for p in sorted(BENCH_DIR.glob("peers_*.py"))]
    if only:
        wanted = [w.strip() for w in only.split(",") if w.strip()]
        names = [n for n in names if any(w == n or w in n for w in wanted)]
    return [f"bench.{n}" for n in names]


# --------------------------------------------------------------------------- rows
def failed_row(module: str, error: str, seconds: float | None = None) -> dict:
    """The row a module that could not run becomes."""
    return {"kernel": module.split(".")[-1], "size": "", "throughput": None, "unit": "",
            "seconds": seconds, "peak_mem_mb": None, "bound_fraction": None,
            "notes": error.strip().splitlines()[-1][:300] if error.strip() else "failed",
            "error": error[-4000:], "status": "failed", "module": module}


def normalise(row: dict, module: str, proc_peak_mb: float | None, backend: str) -> dict:
    """Fill the standard keys; non-numeric numbers become None and mark the row failed."""
    out = dict(row) if isinstance(row, dict) else {"kernel": repr(row)[:80], "status": "failed",
                                                   "notes": "row is not a dict"}
    out.setdefault("kernel", "?")
    out["size"] = str(out.get("size", ""))
    out.setdefault("unit", "")
    out.setdefault("notes", "")
    out["notes"] = str(out["notes"])
    for k in ("throughput", "seconds", "peak_mem_mb", "bound_fraction", "spread"):
        v = out.get(k)
        try:
            out[k] = None if v is None else float(v)
        except (TypeError, ValueError):
            out[k] = None
    if out.get("peak_mem_mb") is None and proc_peak_mb is not None:
        out["peak_mem_mb"] = proc_peak_mb
        out["peak_mem_is_process"] = True
    if out.get("status") not in ("failed", "skipped"):
        out["status"] = "ok" if out["throughput"] is not None else "failed"
    out["module"] = module
    out["backend"] = out.get("backend", backend)
    return out


def exit_status(rows: list[dict]) -> int:
    """0 when every row of ours ran (or skipped by design); 1 otherwise.

    Ours: every row of a ``bench_*`` module and every ``tool = usdfire`` row.
    A peer tool's row (``tool`` another name, or a whole ``peers_*`` module the
    budget left out) that was *skipped for time* (notes ``skipped: ...``) is
    reported in the table's "Failed or skipped" section but does not fail the
    run; a peer row that failed for another reason (a crash) still does.
    A row with status ``skipped`` (:func:`bench.common.by_design_skip`: a
    module that needs an argument the harness does not pass, such as a second
    checkout to compare with) is listed the same way and does not fail the run.
    """
    for r in rows:
        if r.get("status") in ("ok", "skipped"):
            continue
        peer = r.get("tool", "usdfire") != "usdfire" or (
            str(r.get("module", "")).startswith("bench.peers_") and "tool" not in r
            and str(r.get("kernel", "")).startswith("peers_"))
        if peer and str(r.get("notes", "")).startswith("skipped:"):
            continue
        return 1
    return 0


# --------------------------------------------------------------------------- worker side
def worker(module: str, quick: bool, rows_path: str) -> int:
    """Run one module's ``run(quick)`` in this (sub)process and write its rows as JSON."""
    import importlib

    from bench import common
    res: dict = {"module": module}
    t0 = time.perf_counter()
    try:
        mod = importlib.import_module(module)
        res["import_s"] = time.perf_counter() - t0
        fn = getattr(mod, "run", None)
        if not callable(fn):
            raise AttributeError(f"{module} has no run(quick=False) function")
        common.reset_peak_memory()
        res["base_rss_mb"] = common.rss_mb()
        t1 = time.perf_counter()
        rows = fn(quick=quick)
        res["run_s"] = time.perf_counter() - t1
        if not isinstance(rows, list):
            raise TypeError(f"{module}.run returned {type(rows).__name__}, not a list of dicts")
        res["rows"] = rows
    except BaseException:  # noqa: BLE001 - the parent turns it into a failed row
        res["error"] = traceback.format_exc()
    res["proc_peak_mb"] = common.peak_memory_mb()
    Path(rows_path).write_text(json.dumps(res, default=_json_default))
    return 0


def _json_default(o):
    try:
        import numpy as np
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:
        pass
    return str(o)


# --------------------------------------------------------------------------- parent side
def run_module(module: str, quick: bool, timeout: float, env: dict, backend: str) -> tuple[list[dict], dict]:
    """Run a module in a subprocess; always returns rows (failed rows on any error)."""
    with tempfile.TemporaryDirectory(prefix="usdfire-bench-") as td:
        rows_path = os.path.join(td, "rows.json")
        cmd = [sys.executable, "-m", "bench", "--worker", module, "--rows", rows_path]
        if quick:
            cmd.append("--quick")
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, cwd=str(REPO), env=env, capture_output=True, text=True,
                                  timeout=max(1.0, timeout))
        except subprocess.TimeoutExpired as exc:
            wall = time.perf_counter() - t0
            tail = (exc.stderr or b"")
            tail = tail.decode(errors="replace") if isinstance(tail, bytes) else tail
            return [failed_row(module, f"{tail[-1500:]}\ntimeout after {timeout:.0f}s", wall)], \
                {"module": module, "wall_s": wall, "timeout": True}
        wall = time.perf_counter() - t0
        meta = {"module": module, "wall_s": wall, "rc": proc.returncode}
        try:
            res = json.loads(Path(rows_path).read_text())
        except (OSError, ValueError):
            err = (proc.stderr or "")[-3000:] or f"exit status {proc.returncode}, no output"
            return [failed_row(module, err + f"\nexit status {proc.returncode}", wall)], meta
    meta.update({k: res.get(k) for k in ("import_s", "run_s", "proc_peak_mb", "base_rss_mb")})
    if "error" in res:
        rows = [failed_row(module, res["error"], wall)]
        # rows produced before the error are lost by design: run() raised
        return rows, meta
    rows = [normalise(r, module, res.get("proc_peak_mb"), backend) for r in res.get("rows", [])]
    if not rows:
        rows = [failed_row(module, f"{module}.run returned no rows", wall)]
    return rows, meta


def triad_subprocess(env: dict, timeout: float = 240.0) -> dict:
    """The triad in a fresh process (nothing else resident), as a dict."""
    code = ("import json; from bench.common import measure_triad_all; "
            "print('TRIAD' + json.dumps(measure_triad_all()))")
    e = dict(env)
    e.pop("USDFIRE_BENCH_TRIAD_GBS", None)
    proc = subprocess.run([sys.executable, "-c", code], cwd=str(REPO), env=e, capture_output=True,
                          text=True, timeout=timeout)
    for line in proc.stdout.splitlines():
        if line.startswith("TRIAD"):
            return json.loads(line[5:])
    raise RuntimeError(f"triad failed: {proc.stderr[-2000:]}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, fewer repeats (~3 min)")
    ap.add_argument("--only", default=None, help="comma-separated module names or substrings (e.g. fluid,peers_lbm)")
    ap.add_argument("--out", default=str(BENCH_DIR / "out"), help="output folder (default bench/out)")
    ap.add_argument("--budget", type=float, default=None, help="whole-run time limit, s (default 1800 full, 240 quick)")
    ap.add_argument("--list", action="store_true", help="list the modules and exit")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--rows", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        return worker(a.worker, a.quick, a.rows)

    from bench import common, report
    modules = discover(a.only)
    if a.list:
        print("\n".join(modules))
        return 0
    mode = "quick" if a.quick else "full"
    budget = a.budget if a.budget is not None else DEFAULT_BUDGET[mode]
    t_start = time.perf_counter()
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    machine = common.machine_info()
    backend = machine["backend"]
    print(f"[bench] {machine['cpu']}, {machine['cpus_available']} cpus, backend {backend}, "
          f"load {machine['loadavg'][0]:.2f}; modules: {', '.join(m.split('.')[-1] for m in modules)}",
          flush=True)
    try:
        triad = triad_subprocess(env)
    except Exception as exc:  # without a bound the fractions are blank, the timings still count
        triad = {"bound_gbs": None, "error": str(exc)}
    if triad.get("bound_gbs"):
        env[common.TRIAD_ENV] = repr(float(triad["bound_gbs"]))
        print(f"[bench] triad: Dr.Jit {triad.get('drjit_gbs', float('nan')):.2f} GB/s, numpy "
              f"{triad.get('numpy_gbs', float('nan')):.2f} GB/s -> bound {triad['bound_gbs']:.2f} GB/s",
              flush=True)
    rows: list[dict] = []
    metas: list[dict] = []
    for m in modules:
        left = budget - (time.perf_counter() - t_start)
        if left < 10:
            rows.append(failed_row(m, f"skipped: the run's time budget ({budget:.0f}s) was used up"))
            continue
        limit = min(module_limit(m, mode), left)
        print(f"[bench] {m} (limit {limit:.0f}s) ...", flush=True)
        env[common.DEADLINE_ENV] = repr(time.time() + limit - 5.0)
        r, meta = run_module(m, a.quick, limit, env, backend)
        # the module's own bound fraction used its own triad; re-base where it says its bytes/unit
        for row in r:
            report.rebase_fraction(row, triad.get("bound_gbs"))
        rows += r
        metas.append(meta)
        ok = sum(1 for x in r if x.get("status") == "ok")
        print(f"[bench]   {ok}/{len(r)} rows ok in {meta.get('wall_s', 0):.1f}s", flush=True)
    machine["loadavg_after"] = common.loadavg()
    result = {"machine": machine, "triad": triad, "mode": mode, "modules": metas, "rows": rows,
              "wall_s": time.perf_counter() - t_start, "command": " ".join(["python -m bench"] + (argv or sys.argv[1:]))}
    out = Path(a.out)
    md = report.write_all(result, out)
    print(md)
    print(f"[bench] wrote {out / 'results.json'} and {out / 'results.md'} in {result['wall_s']:.0f}s")
    return exit_status(rows)


if __name__ == "__main__":
    sys.exit(main())
