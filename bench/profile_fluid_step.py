"""Where one smoke step's time goes: Dr.Jit's kernel history of one ``peers_fluid`` step.

    .venv/bin/python -m bench.profile_fluid_step [N] [--plain]

Runs the ``peers_fluid`` problem at N³ (default 64) with usdfire's default
multigrid-preconditioned CG (``--plain``: plain CG), two warm-up steps, then one
step with ``JitFlag.KernelHistory`` on. Prints the step's wall time, the number
of launches and their summed execution time (wall minus that is the Python
side: tracing and waits between launches), and the launches grouped by
(kind, width, operation count), most expensive first. Not a ``bench_*``
module: it measures no target, it explains one.
"""
from __future__ import annotations

import sys
import time
from collections import defaultdict


def profile(n: int = 64, multigrid: bool = True, top: int = 12) -> dict:
    from usdfire.backend import dr
    from bench.peers_fluid import Usdfire

    class Tool(Usdfire):
        pass
    Tool.multigrid = multigrid
    tool = Tool(n)
    for _ in range(2):
        tool.step()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()                      # clear
    t0 = time.perf_counter()
    tool.step()
    wall = time.perf_counter() - t0
    hist = dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    groups: dict = defaultdict(lambda: [0, 0.0])
    for k in hist:
        key = (str(k["type"]).split(".")[-1], k.get("size"), k.get("operation_count"))
        groups[key][0] += 1
        groups[key][1] += k.get("execution_time", 0.0) / 1e3     # ms -> s
    exec_s = sum(v[1] for v in groups.values())
    rows = sorted(groups.items(), key=lambda kv: -kv[1][1])[:top]
    return {"wall_s": wall, "launches": len(hist), "exec_s": exec_s, "top": rows}


def main(argv: list[str]) -> int:
    n = int(next((a for a in argv if a.isdigit()), 64))
    r = profile(n, multigrid="--plain" not in argv)
    print(f"{n}^3: wall {r['wall_s']:.3f} s, {r['launches']} launches, {r['exec_s']:.3f} s in kernels")
    for (kind, width, ops), (count, sec) in r["top"]:
        print(f"  {kind:12s} width {width!s:>8} ops {ops!s:>5}: x{count:<5d} {sec:.3f} s ({1e3 * sec / count:.3f} ms each)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
