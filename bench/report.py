"""The benchmark report: rows rebased on the run's triad, the Markdown tables
(``bench/out/results.md``, the source of ``bench/RESULTS.md``) and the results files.

Timing and the machine bound are :mod:`bench.common`; this module only formats.
"""
from __future__ import annotations

import json
from pathlib import Path

from bench import targets
from bench.common import TRIAD_N


def rebase_fraction(row: dict, bound_gbs: float | None) -> None:
    """Recompute ``bound_fraction`` against the run's triad when the row states ``bytes_per_unit``.

    ``bytes_per_unit`` is the bytes moved per unit of ``throughput`` (e.g. 152
    for D3Q19 cell updates when throughput is in cell updates/s; with a unit
    prefixed ``M``/``G`` the throughput is scaled by 1e6/1e9 first).
    """
    bpu = row.get("bytes_per_unit")
    thr = row.get("throughput")
    if not bound_gbs or bpu is None or thr is None:
        return
    scale = {"K": 1e3, "M": 1e6, "G": 1e9}.get(str(row.get("unit", ""))[:1], 1.0)
    try:
        row["bound_fraction_module"] = row.get("bound_fraction")
        row["bound_fraction"] = float(thr) * scale * float(bpu) / (bound_gbs * 1e9)
    except (TypeError, ValueError):
        pass


def _fmt(v, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    if f != f:
        return "nan"
    if f == 0:
        return "0"
    a = abs(f)
    if a >= 1e5 or a < 1e-3:
        return f"{f:.{digits - 1}e}"
    return f"{f:.{digits}g}" if a < 1000 else f"{f:.0f}"


def _cell(s) -> str:
    return str(s).replace("|", "/").replace("\n", " ")


def _key(r: dict) -> tuple:
    return (r.get("module"), r.get("kernel"), r.get("size"), r.get("tool", "usdfire"))


def markdown(result: dict, other: dict | None = None) -> str:
    """The Markdown report of one run; ``other`` = a run on the other backend (GPU/CPU column)."""
    m, tri = result.get("machine", {}), result.get("triad", {})
    backend = m.get("backend", "llvm")
    cpu_res, gpu_res = (result, other) if backend != "cuda" else (other, result)
    L = []
    L.append(f"# usdfire benchmarks ({result.get('mode', '?')} run)")
    L.append("")
    L.append(f"- machine: {m.get('cpu')}, {m.get('cpus_available')} of {m.get('logical_cpus')} logical CPUs, "
             f"{m.get('mem_total_gb')} GB RAM, {m.get('os')}")
    L.append(f"- software: Python {m.get('python')}, numpy {m.get('numpy')}, drjit {m.get('drjit')} "
             f"({backend} backend, {m.get('drjit_threads')} threads), mitsuba {m.get('mitsuba')}; peers "
             + ", ".join(f"{k} {v}" for k, v in (m.get("peers") or {}).items()))
    if m.get("gpu"):
        L.append(f"- GPU: {m['gpu']}")
    la0, la1 = m.get("loadavg"), m.get("loadavg_after")
    if la0:
        L.append(f"- load average (1/5/15 min) before: {' / '.join(_fmt(x, 2) for x in la0)}"
                 + (f"; after: {' / '.join(_fmt(x, 2) for x in la1)}" if la1 else ""))
    L.append(f"- commit {m.get('git', '?')}, {m.get('time', '')}, whole run {_fmt(result.get('wall_s'))} s, "
             f"command `{result.get('command', 'python -m bench')}`")
    if tri.get("bound_gbs"):
        L.append(f"- **bound**: fused triad a = b + s·c over {tri.get('n', TRIAD_N) // 2 ** 20} M float32 "
                 f"(12 B/element): Dr.Jit {_fmt(tri.get('drjit_gbs'))} GB/s (spread {_fmt(tri.get('drjit_spread'), 2)}), "
                 f"numpy blocked {_fmt(tri.get('numpy_gbs'))} GB/s (spread {_fmt(tri.get('numpy_spread'), 2)}); "
                 f"bound = {_fmt(tri['bound_gbs'])} GB/s ({tri.get('bound_by')})")
    else:
        L.append(f"- **bound**: triad failed ({tri.get('error', '?')}); fractions left blank")
    L.append("")
    L.append("Spread = (max − min) / median of the repeated timings. Fractions of the bound use "
             "the bytes per cell of docs/validation.md and the triad of this run.")
    L.append("")

    rows = result.get("rows", [])
    L.append("## Targets")
    L.append("")
    L.append("| target | bound | measured | verdict |")
    L.append("|---|---|---|---|")
    for line in targets.check(rows):
        L.append("| " + " | ".join(_cell(x) for x in line) + " |")
    L.append("")
    ours = [r for r in rows if r.get("status") == "ok" and r.get("tool", "usdfire") == "usdfire"
            and not r.get("scaling")]
    other_rows = {_key(r): r for r in (other or {}).get("rows", []) if r.get("status") == "ok"}
    L.append("## Kernels")
    L.append("")
    L.append("| kernel | size | throughput (CPU) | unit | fraction of bound (CPU) | throughput (GPU) | "
             "fraction of bound (GPU) | peak MB | spread | notes |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for r in ours:
        o = other_rows.get(_key(r))
        c, g = (r, o) if backend != "cuda" else (o, r)
        mem = _fmt(r.get("peak_mem_mb")) + ("ᵖ" if r.get("peak_mem_is_process") else "")
        L.append("| " + " | ".join(_cell(x) for x in (
            r.get("kernel"), r.get("size"), _fmt(c.get("throughput")) if c else "–", r.get("unit"),
            _fmt(c.get("bound_fraction")) if c else "–", _fmt(g.get("throughput")) if g else "–",
            _fmt(g.get("bound_fraction")) if g else "–", mem, _fmt(r.get("spread"), 2),
            r.get("notes", ""))) + " |")
    L.append("")
    L.append("ᵖ: the module reported no peak memory; the value is its subprocess's peak RSS "
             "(interpreter and libraries included).")
    L.append("")

    groups: dict = {}
    for r in rows:
        if r.get("group") and not r.get("scaling"):
            groups.setdefault((r["group"], r.get("size")), []).append(r)
    if groups:
        L.append("## Peers (same run, same grid and settings)")
        L.append("")
        L.append("| comparison | size | usdfire s | peer | peer s | ratio peer/ours | peer spread | notes |")
        L.append("|---|---|---|---|---|---|---|---|")
        for (grp, size), rs in groups.items():
            base = next((r for r in rs if r.get("tool") == "usdfire" and r.get("status") == "ok"), None)
            for r in rs:
                if r.get("tool") == "usdfire":
                    continue
                ratio = (r["seconds"] / base["seconds"]) if (base and r.get("seconds") and base.get("seconds")
                                                              and r.get("status") == "ok") else None
                L.append("| " + " | ".join(_cell(x) for x in (
                    r.get("kernel") if r.get("status") == "ok" else grp, size,
                    _fmt(base.get("seconds")) if base else "–", r.get("tool"),
                    _fmt(r.get("seconds")) if r.get("status") == "ok" else "failed",
                    _fmt(ratio), _fmt(r.get("spread"), 2), r.get("notes", ""))) + " |")
        L.append("")

    scal: dict = {}
    for r in rows:
        if r.get("scaling") and r.get("status") == "ok":
            scal.setdefault(r["scaling"], []).append(r)
    if scal:
        L.append("## Scaling")
        L.append("")
        L.append("| series | size | work | seconds | seconds per unit of work | cost growth / work growth | notes |")
        L.append("|---|---|---|---|---|---|---|")
        for name, rs in scal.items():
            rs = sorted(rs, key=lambda r: r.get("work") or 0)
            w0 = rs[0].get("work") or None
            s0 = rs[0].get("seconds") or None
            for r in rs:
                w, s = r.get("work"), r.get("seconds")
                per = s / w if (w and s) else None
                growth = ((s / s0) / (w / w0)) if (w and s and w0 and s0) else None
                L.append("| " + " | ".join(_cell(x) for x in (
                    name, r.get("size"), f"{_fmt(w)} {r.get('work_unit', '')}", _fmt(s), _fmt(per),
                    _fmt(growth), r.get("notes", ""))) + " |")
        L.append("")
        L.append("cost growth / work growth = (t / t₀) / (work / work₀): 1 is linear scaling; below 1 the "
                 "small size is overhead-bound, above 1 the large one falls out of cache or grows superlinearly.")
        L.append("")

    bad = [r for r in rows if r.get("status") != "ok"]
    if bad:
        L.append("## Failed or skipped")
        L.append("")
        L.append("| module | kernel | size | tool | error |")
        L.append("|---|---|---|---|---|")
        for r in bad:
            L.append("| " + " | ".join(_cell(x) for x in (r.get("module"), r.get("kernel"), r.get("size"),
                                                           r.get("tool", ""), r.get("notes", ""))) + " |")
        L.append("")
    return "\n".join(L)


def write_all(result: dict, out_dir) -> str:
    """Write results.json, results_<backend>.json and results.md into ``out_dir``; return the Markdown."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    backend = result.get("machine", {}).get("backend", "llvm")
    text = json.dumps(result, indent=1, default=str)
    (out / "results.json").write_text(text)
    (out / f"results_{backend}.json").write_text(text)
    other = None
    other_path = out / f"results_{'llvm' if backend == 'cuda' else 'cuda'}.json"
    if other_path.exists():
        try:
            other = json.loads(other_path.read_text())
        except ValueError:
            other = None
    md = markdown(result, other)
    (out / "results.md").write_text(md + "\n")
    return md
