"""The performance targets the project has set itself, checked against one run's rows.

Each target names the rows it reads (by module, kernel and size), what it
measures, and the bound. :func:`check` turns a run's rows into one line per
target: the measured value, the bound, met / not met, or "not measured" when
a row is missing (skipped for time, failed). The report prints them first;
they do not change ``python -m bench``'s exit status, which says whether every
benchmark *ran*, not whether it met its target.

Ratios to a peer are medians of per-round ratios (``times`` of rows timed in
interleaved rounds), so a drift in the machine's load falls on both sides.
"""
from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Callable

SMOKE = "smoke step (SL advect + buoyancy + 96 CG iters)"


@dataclass(frozen=True)
class Target:
    what: str                      #: the claim, in words
    bound: str                     #: the bound, in words ("≥ 3×")
    measure: Callable[[list[dict]], tuple[float, str] | None]   #: (value, text) or None
    ok: Callable[[float], bool]


def _find(rows: list[dict], module: str, kernel: str, size: str = "", tool: str | None = None,
          group: str | None = None) -> dict | None:
    for r in rows:
        if (r.get("status") == "ok" and r.get("module") == module and r.get("kernel") == kernel
                and size in str(r.get("size", "")) and (tool is None or r.get("tool") == tool)
                and (group is None or r.get("group") == group)):
            return r
    return None


def _round_ratio(peer: dict, ours: dict) -> float:
    """Median over interleaved rounds of peer time / our time (or of the medians)."""
    a, b = peer.get("times"), ours.get("times")
    if a and b and len(a) == len(b):
        return statistics.median(x / y for x, y in zip(a, b))
    return peer["seconds"] / ours["seconds"]


def _smoke_vs_taichi(n: int):
    def measure(rows):
        ours = _find(rows, "bench.peers_fluid", SMOKE, f"{n}^3", "usdfire", "fluid-step")
        peer = _find(rows, "bench.peers_fluid", SMOKE, f"{n}^3", "taichi", "fluid-step")
        if not (ours and peer):
            return None
        r = _round_ratio(peer, ours)
        return r, f"{r:.2f}× (usdfire {ours['seconds']:.3g} s, Taichi {peer['seconds']:.3g} s)"
    return measure


def _front_rate(kernel: str, size: str):
    def measure(rows):
        r = _find(rows, "bench.bench_surface", kernel, size)
        if not r:
            return None
        return r["throughput"], f"{r['throughput'] / 1e6:.2f} M vertex-steps/s"
    return measure


def _front_linearity(rows):
    small = _find(rows, "bench.bench_surface", "surface.front_step (Dr.Jit)", "100352 tris")
    big = _find(rows, "bench.bench_surface", "surface.front_step (fine mesh) (Dr.Jit)", "1002528 tris")
    if not (small and big):
        return None
    r = big["throughput"] / small["throughput"]
    return r, f"{r:.2f} (1M: {big['throughput'] / 1e6:.2f} M, 100k: {small['throughput'] / 1e6:.2f} M vertex-steps/s)"


def _render_frame(rows):
    r = _find(rows, "bench.bench_render", "render_frame", "960x540x64spp")
    return (r["seconds"], f"{r['seconds']:.2f} s") if r else None


def _splat_share(n: int):
    def measure(rows):
        r = _find(rows, "bench.bench_determinism", "emitter splat (deterministic)", f"{n} emitters")
        if not r or r.get("splat_share_of_step") is None:
            return None
        share = float(r["splat_share_of_step"])
        det = "bit-identical" if r.get("deterministic") else "NOT bit-identical"
        return (share if r.get("deterministic") else float("inf")), f"{100 * share:.1f} % of the step, {det}"
    return measure


TARGETS: tuple[Target, ...] = (
    Target("smoke step 64³, plain CG, Taichi ÷ usdfire", "≥ 2×", _smoke_vs_taichi(64), lambda v: v >= 2.0),
    Target("smoke step 128³, plain CG, Taichi ÷ usdfire", "≥ 3×", _smoke_vs_taichi(128), lambda v: v >= 3.0),
    Target("smoke step 256³, plain CG, Taichi ÷ usdfire", "≥ 2×", _smoke_vs_taichi(256), lambda v: v >= 2.0),
    Target("deterministic emitter splat, 1 000 emitters at 64³", "≤ 5 % of the step, repeatable",
           _splat_share(1000), lambda v: v <= 0.05),
    Target("fronts, Dr.Jit step, 100k triangles", "≥ 5 M vertex-steps/s",
           _front_rate("surface.front_step (Dr.Jit)", "100352 tris"), lambda v: v >= 5e6),
    Target("fronts, Dr.Jit step, cost linear to 1M triangles: rate at 1M ÷ rate at 100k", "≥ 0.8",
           _front_linearity, lambda v: v >= 0.8),
    Target("render frame 960×540, 64 spp, 200 flames", "≤ 5 s", _render_frame, lambda v: v <= 5.0),
)


def check(rows: list[dict]) -> list[tuple[str, str, str, str]]:
    """(what, bound, measured, verdict) per target; verdict "met", "not met" or "not measured"."""
    out = []
    for t in TARGETS:
        m = t.measure(rows)
        if m is None:
            out.append((t.what, t.bound, "–", "not measured"))
        else:
            value, text = m
            out.append((t.what, t.bound, text, "met" if t.ok(value) else "not met"))
    return out
