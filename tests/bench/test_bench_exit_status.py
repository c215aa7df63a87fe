"""``make bench`` exit status: a peer skipped for time is reported, not failed."""
from __future__ import annotations

from bench import __main__ as harness
from bench.common import skipped_row


def _ok(kernel, tool=None, module="bench.bench_x"):
    r = {"kernel": kernel, "status": "ok", "throughput": 1.0, "module": module}
    if tool:
        r["tool"] = tool
    return r


def test_all_ours_ran_and_a_peer_skipped_for_time_exits_0():
    peer_skip = dict(skipped_row("fluid step", "128^3", 300.0, tool="phiflow"), module="bench.peers_fluid")
    budget_skip = harness.failed_row("bench.peers_scaling", "skipped: the run's time budget (870s) was used up")
    rows = [_ok("step"), _ok("step", tool="usdfire", module="bench.peers_fluid"), peer_skip, budget_skip]
    assert harness.exit_status(rows) == 0


def test_a_row_of_ours_failed_or_skipped_or_a_peer_crash_exits_1():
    assert harness.exit_status([_ok("a"), harness.failed_row("bench.bench_fluid", "Traceback\nValueError")]) == 1
    ours_skipped = dict(skipped_row("fluid step", "128^3", 300.0), module="bench.peers_fluid")
    assert harness.exit_status([_ok("a"), ours_skipped]) == 1          # tool usdfire: ours
    ours_budget = harness.failed_row("bench.bench_voxel", "skipped: the run's time budget (870s) was used up")
    assert harness.exit_status([ours_budget]) == 1
    crash = dict(harness.failed_row("bench.peers_fluid", "Traceback\nImportError: phi"), tool="phiflow")
    assert harness.exit_status([_ok("a"), crash]) == 1


def test_a_row_skipped_by_design_is_kept_and_exits_0():
    from bench.common import by_design_skip
    row = harness.normalise(by_design_skip("render_frame before/after", "needs --base"), "bench.bench_x",
                            None, "llvm")
    assert row["status"] == "skipped"           # normalise does not turn it into "failed"
    assert harness.exit_status([_ok("a"), row]) == 0
    assert harness.exit_status([row, harness.failed_row("bench.bench_y", "Traceback\nKeyError")]) == 1


def test_every_bench_module_has_run():
    """Every module ``python -m bench`` picks up defines ``run(quick=...)`` (read, not imported:
    importing would load Dr.Jit, Mitsuba and the peers)."""
    import ast
    for name in harness.discover():
        path = harness.BENCH_DIR / (name.split(".")[-1] + ".py")
        tree = ast.parse(path.read_text())
        fns = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
        assert "run" in fns, f"{name} has no run()"
        args = [a.arg for a in fns["run"].args.args + fns["run"].args.kwonlyargs]
        assert "quick" in args, f"{name}.run takes no quick argument"
