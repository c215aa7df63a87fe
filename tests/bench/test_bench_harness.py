"""The benchmark harness: rows, failed modules, JSON and Markdown output (no timings asserted)."""
import json
import sys

from bench import __main__ as harness
from bench import common, report


def _result(rows, backend="llvm"):
    return {"machine": {"backend": backend, "cpu": "test cpu", "loadavg": (1.0, 1.0, 1.0)},
            "triad": {"bound_gbs": 10.0, "drjit_gbs": 10.0, "numpy_gbs": 5.0, "bound_by": "drjit"},
            "mode": "quick", "rows": rows, "wall_s": 1.0}


def _ok(kernel, size, seconds, tool="usdfire", **kw):
    return harness.normalise(dict({"kernel": kernel, "size": size, "throughput": 1.0 / seconds,
                                   "unit": "Mcell/s", "seconds": seconds, "peak_mem_mb": 12.0,
                                   "bound_fraction": None, "notes": "n", "tool": tool}, **kw),
                             "bench.fake", None, "llvm")


def test_normalise_fills_keys_and_marks_non_numeric_failed():
    r = harness.normalise({"kernel": "k", "throughput": "fast"}, "bench.x", 42.0, "llvm")
    assert r["status"] == "failed" and r["throughput"] is None
    assert r["peak_mem_mb"] == 42.0 and r["peak_mem_is_process"]
    assert set(common.ROW_KEYS) <= set(r)


def test_rebase_fraction_uses_bytes_per_unit():
    # 100 MLUPS * 152 B = 15.2 GB/s over a 20 GB/s bound = 0.76 (exact arithmetic)
    row = {"throughput": 100.0, "unit": "MLUPS", "bytes_per_unit": 152, "bound_fraction": 0.5}
    report.rebase_fraction(row, 20.0)
    assert abs(row["bound_fraction"] - 0.76) < 1e-12 and row["bound_fraction_module"] == 0.5


def test_failing_and_bad_modules_become_failed_rows(tmp_path, monkeypatch):
    pkg = tmp_path / "fakebench"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "boom.py").write_text("def run(quick=False):\n    raise RuntimeError('kaboom 123')\n")
    (pkg / "norun.py").write_text("X = 1\n")
    (pkg / "good.py").write_text("def run(quick=False):\n    return [{'kernel': 'k', 'size': '1',"
                                 " 'throughput': 2.0, 'unit': 'u', 'seconds': 0.5}]\n")
    (pkg / "dies.py").write_text("import os\ndef run(quick=False):\n    os._exit(3)\n")
    env = dict(__import__("os").environ)
    env["PYTHONPATH"] = f"{tmp_path}:{harness.REPO}"
    rows, _ = harness.run_module("fakebench.boom", True, 60, env, "llvm")
    assert len(rows) == 1 and rows[0]["status"] == "failed" and "kaboom 123" in rows[0]["notes"]
    rows, _ = harness.run_module("fakebench.norun", True, 60, env, "llvm")
    assert rows[0]["status"] == "failed" and "no run" in rows[0]["notes"]
    rows, _ = harness.run_module("fakebench.dies", True, 60, env, "llvm")
    assert rows[0]["status"] == "failed" and "exit status 3" in rows[0]["error"]
    rows, meta = harness.run_module("fakebench.missing", True, 60, env, "llvm")
    assert rows[0]["status"] == "failed" and "ModuleNotFoundError" in rows[0]["notes"]
    rows, meta = harness.run_module("fakebench.good", True, 60, env, "llvm")
    assert rows[0]["status"] == "ok" and rows[0]["throughput"] == 2.0 and meta["proc_peak_mb"] > 0


def test_timeout_becomes_failed_row(tmp_path):
    pkg = tmp_path / "fakebench2"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "slow.py").write_text("import time\ndef run(quick=False):\n    time.sleep(60)\n")
    env = dict(__import__("os").environ)
    env["PYTHONPATH"] = f"{tmp_path}:{harness.REPO}"
    rows, meta = harness.run_module("fakebench2.slow", True, 3, env, "llvm")
    assert rows[0]["status"] == "failed" and "timeout" in rows[0]["notes"] and meta["timeout"]


def test_writer_tables_peers_scaling_and_gpu_column(tmp_path):
    rows = [_ok("step", "64^3", 2.0, group="g"), _ok("step", "64^3", 6.0, tool="peerx", group="g"),
            _ok("adv", "8", 1.0, scaling="s", work=8.0, work_unit="cells"),
            _ok("adv", "16", 4.0, scaling="s", work=16.0, work_unit="cells"),
            harness.failed_row("bench.broken", "Traceback\nValueError: nope")]
    md = report.write_all(_result(rows), tmp_path)
    data = json.loads((tmp_path / "results.json").read_text())
    assert len(data["rows"]) == 5 and (tmp_path / "results_llvm.json").exists()
    assert (tmp_path / "results.md").read_text().strip() == md.strip()
    # peer ratio = 6 / 2 = 3 ; scaling growth = (4/1)/(16/8) = 2
    peer_line = next(l for l in md.splitlines() if "| peerx |" in l)
    assert "| 3 |" in peer_line
    scal_line = next(l for l in md.splitlines() if l.startswith("| s | 16 |"))
    assert "| 2 |" in scal_line
    assert "bench.broken" in md and "ValueError: nope" in md
    # a CUDA run next to it fills the GPU column of the same kernel
    gpu = [_ok("step", "64^3", 0.5, group="g")]
    gpu[0]["backend"] = "cuda"
    report.write_all(_result(gpu, backend="cuda"), tmp_path)
    md2 = (tmp_path / "results.md").read_text()
    line = next(l for l in md2.splitlines() if l.startswith("| step | 64^3 |"))
    cells = [c.strip() for c in line.split("|")]
    assert cells[3] == "0.5" and cells[6] == "2"      # CPU throughput 1/2, GPU 1/0.5


def test_timeit_and_peak_memory_helpers():
    med, spread = common.timeit(lambda: sum(range(1000)), warmup=1, repeat=3)
    assert med > 0 and spread >= 0
    import numpy as np
    with common.PeakMemory() as pm:
        a = np.ones(256 * 2 ** 20 // 8)     # 256 MiB, touched
        a += 1
    del a
    if pm.exact:
        # the RSS high-water mark saw the array; the margin allows for memory that other
        # threads (Dr.Jit's, earlier tests' renderers) give back during the section, which
        # lowers the RSS under the entry value the delta is taken from
        assert pm.delta_mb > 128
