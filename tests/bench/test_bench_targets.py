"""The report's target lines: met, not met and not measured from a run's rows."""
from __future__ import annotations

from bench import report, targets


def _smoke(n, tool, times):
    return {"module": "bench.peers_fluid", "kernel": targets.SMOKE, "size": f"{n}^3", "tool": tool,
            "group": "fluid-step", "status": "ok", "seconds": sorted(times)[len(times) // 2], "times": times}


def _verdicts(rows):
    return {what: verdict for what, _, _, verdict in targets.check(rows)}


def test_ratio_is_the_median_of_per_round_ratios():
    # round ratios 4, 2, 2.5: median 2.5 (the ratio of the medians would be 3.0)
    rows = [_smoke(128, "usdfire", [1.0, 2.0, 2.0]), _smoke(128, "taichi", [4.0, 4.0, 5.0])]
    line = next(x for x in targets.check(rows) if x[0].startswith("smoke step 128"))
    assert line[2].startswith("2.50×") and line[3] == "not met"


def test_met_not_met_and_missing_rows():
    rows = [_smoke(64, "usdfire", [0.1, 0.1]), _smoke(64, "taichi", [0.5, 0.5]),
            {"module": "bench.bench_render", "kernel": "render_frame", "size": "200 flames, 960x540x64spp",
             "status": "ok", "seconds": 7.5},
            {"module": "bench.bench_render", "kernel": "render_frame", "size": "200 flames, 960x540x64spp",
             "status": "failed", "seconds": 1.0}]
    v = _verdicts(rows)
    assert v["smoke step 64³, plain CG, Taichi ÷ usdfire"] == "met"
    assert v["render frame 960×540, 64 spp, 200 flames"] == "not met"      # the failed row is not read
    assert v["smoke step 256³, plain CG, Taichi ÷ usdfire"] == "not measured"


def test_a_splat_that_is_not_repeatable_fails_its_target_however_cheap():
    row = {"module": "bench.bench_determinism", "kernel": "emitter splat (deterministic)",
           "size": "1000 emitters, 64^3", "status": "ok", "splat_share_of_step": 0.01, "deterministic": False}
    assert _verdicts([row])["deterministic emitter splat, 1 000 emitters at 64³"] == "not met"
    assert _verdicts([dict(row, deterministic=True)])["deterministic emitter splat, 1 000 emitters at 64³"] == "met"


def test_the_report_prints_the_targets_first():
    md = report.markdown({"rows": [], "machine": {}, "triad": {}})
    assert md.index("## Targets") < md.index("## Kernels")
    assert md.count("not measured") == len(targets.TARGETS)
