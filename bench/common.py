"""Shared benchmark tools: the machine bound (fused triad), timing, peak memory, machine facts.

Everything here is measured in the same run as the kernels it is compared with,
so ratios (fraction of triad bandwidth, peer time / ours) stay meaningful on a
noisy, shared machine even when absolute numbers drift.

* :func:`measure_triad_gbs` — STREAM-style fused triad ``a = b + s*c`` over
  64 M float32 (768 MiB moved per pass: read b, read c, write a = 12 B/elem),
  once in Dr.Jit (``usdfire.backend``, all Dr.Jit threads) and once in numpy
  (cache-blocked so the temporary ``s*c`` never leaves L2: one pass over
  memory, one thread). The better of the two is the machine bound.
  Inside ``python -m bench`` the parent measures it once and hands it to every
  benchmark subprocess through ``USDFIRE_BENCH_TRIAD_GBS``; the function then
  returns that value instead of measuring again.
* :class:`TriadProbe` / :func:`interleaved_fraction` — the triad re-measured
  right before every timed block of a kernel, and the median of the per-round
  fractions: the bound the kernel actually had, on a machine whose bandwidth
  drifts within seconds. :func:`interleaved_fractions` does the same for
  several kernels taken in turn within each round.
* :func:`timeit` — ``(median, spread)`` of repeated calls after warm-up.
* :class:`PeakMemory` / :func:`peak_memory_mb` — resident-set high-water mark
  from ``/proc/self/status`` (VmHWM), reset per section through
  ``/proc/self/clear_refs`` (Linux >= 4.0); falls back to ``getrusage`` maxrss
  (process lifetime peak). tracemalloc cannot see Dr.Jit's allocations; RSS can,
  because the LLVM backend's arrays are ordinary host memory.
* :func:`machine_info` — CPU model, cores, memory, load, library versions, backend.

The report (Markdown tables, results files) is :mod:`bench.report`.
"""
from __future__ import annotations

import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from typing import Callable

TRIAD_ENV = "USDFIRE_BENCH_TRIAD_GBS"
TRIAD_N = 64 * 1024 * 1024          #: elements (float32) of each triad array
TRIAD_BYTES_PER_ELEM = 12           #: read b, read c, write a (no write-allocate counted, as STREAM)

#: keys of a benchmark row (see bench/README.md)
ROW_KEYS = ("kernel", "size", "throughput", "unit", "seconds", "peak_mem_mb", "bound_fraction", "notes")


# --------------------------------------------------------------------------- timing
def timeit(fn: Callable[[], object], warmup: int = 1, repeat: int = 5) -> tuple[float, float]:
    """Median wall time (s) of ``repeat`` calls after ``warmup`` calls, and the spread.

    The spread is ``(max − min) / median`` of the timed calls (0 for one call):
    the relative range a reader should allow when comparing two numbers.
    ``fn`` must block until its work is done (``dr.eval`` + ``dr.sync_thread``).
    """
    st = timeit_stats(fn, warmup, repeat)
    return st["median"], st["spread"]


def timeit_stats(fn: Callable[[], object], warmup: int = 1, repeat: int = 5) -> dict:
    """Like :func:`timeit` but returns ``{"median", "min", "max", "spread", "times"}``."""
    if repeat < 1:
        raise ValueError(f"timeit: repeat = {repeat} must be >= 1")
    for _ in range(max(0, warmup)):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    spread = (max(times) - min(times)) / med if med > 0 and len(times) > 1 else 0.0
    return {"median": med, "min": min(times), "max": max(times), "spread": spread, "times": times}


def dr_sync() -> None:
    """Wait for every queued Dr.Jit kernel (no-op if Dr.Jit is not loaded)."""
    if "drjit" in sys.modules:
        import drjit as dr
        dr.sync_thread()


# --------------------------------------------------------------------------- memory
def _status_kb(field: str) -> float | None:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return float(line.split()[1])
    except OSError:
        return None
    return None


def rss_mb() -> float:
    """Current resident set size, MiB."""
    kb = _status_kb("VmRSS")
    if kb is None:
        try:
            import psutil  # type: ignore
            return psutil.Process().memory_info().rss / 2 ** 20
        except Exception:
            return float("nan")
    return kb / 1024.0


def peak_memory_mb() -> float:
    """Resident-set high-water mark of this process since start or the last reset, MiB."""
    kb = _status_kb("VmHWM")
    if kb is None:
        kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return kb / 1024.0


def reset_peak_memory() -> bool:
    """Reset VmHWM to the current RSS (Linux ``clear_refs`` 5). True when it worked."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


class PeakMemory:
    """Peak resident memory of a code section.

    >>> with PeakMemory() as pm:
    ...     work()
    >>> pm.peak_mb, pm.delta_mb   # process peak during the section; peak − RSS at entry

    Dr.Jit's allocation cache is flushed on entry, so memory the section needs
    is not hidden by buffers an earlier section left in the cache.
    """

    def __enter__(self) -> "PeakMemory":
        if "drjit" in sys.modules:
            import drjit as dr
            try:
                dr.sync_thread()
                dr.flush_malloc_cache()
            except Exception:
                pass
        self.exact = reset_peak_memory()
        self.start_mb = rss_mb()
        self.peak_mb = float("nan")
        self.delta_mb = float("nan")
        return self

    def __exit__(self, *exc) -> None:
        dr_sync()
        self.peak_mb = peak_memory_mb()
        self.delta_mb = max(0.0, self.peak_mb - self.start_mb)


# --------------------------------------------------------------------------- bound
def _triad_drjit(n: int, repeat: int) -> tuple[float, float]:
    from usdfire.backend import Float, dr
    b = dr.arange(Float, n) * 1e-9
    c = dr.full(Float, 2.0, n) + b        # not a literal: a real array in memory
    dr.eval(b, c)
    s = dr.opaque(Float, 1.5)
    out = {}

    def run():
        a = dr.fma(s, c, b)
        dr.eval(a)
        dr.sync_thread()
        out["a"] = a

    med, spread = timeit(run, warmup=2, repeat=repeat)
    a0 = out["a"][n - 1]
    if abs(float(a0) - (1.5 * (2.0 + (n - 1) * 1e-9) + (n - 1) * 1e-9)) > 1e-3:
        raise RuntimeError(f"Dr.Jit triad computed a wrong value {a0}")
    del out, b, c
    return TRIAD_BYTES_PER_ELEM * n / med / 1e9, spread


def _triad_numpy(n: int, repeat: int, block: int = 1 << 15) -> tuple[float, float]:
    import numpy as np
    b = np.arange(n, dtype=np.float32) * np.float32(1e-9)
    c = np.full(n, 2.0, dtype=np.float32)
    a = np.empty(n, dtype=np.float32)
    tmp = np.empty(block, dtype=np.float32)
    s = np.float32(1.5)

    def run():
        # blocked: s*c lands in a cache-resident temporary, so memory sees one read of b
        # and c and one write of a -- a fused triad as far as DRAM is concerned
        for i in range(0, n, block):
            j = min(i + block, n)
            t = tmp[: j - i]
            np.multiply(c[i:j], s, out=t)
            np.add(t, b[i:j], out=a[i:j])

    med, spread = timeit(run, warmup=1, repeat=repeat)
    if not np.isclose(a[-1], 1.5 * 2.0 + (n - 1) * 1e-9, rtol=1e-5):
        raise RuntimeError("numpy triad computed a wrong value")
    return TRIAD_BYTES_PER_ELEM * n / med / 1e9, spread


def measure_triad_all(n: int = TRIAD_N, repeat: int = 5) -> dict:
    """Both triads: ``{"drjit_gbs", "drjit_spread", "numpy_gbs", "numpy_spread", "bound_gbs", "bound_by"}``."""
    res: dict = {"n": n, "bytes_per_elem": TRIAD_BYTES_PER_ELEM}
    for name, fn in (("drjit", _triad_drjit), ("numpy", _triad_numpy)):
        try:
            gbs, spread = fn(n, repeat)
            res[f"{name}_gbs"], res[f"{name}_spread"] = gbs, spread
        except Exception as exc:  # a backend that cannot run must not hide the other
            res[f"{name}_gbs"], res[f"{name}_spread"] = float("nan"), float("nan")
            res[f"{name}_error"] = f"{type(exc).__name__}: {exc}"
    cands = [(res[f"{k}_gbs"], k) for k in ("drjit", "numpy") if res[f"{k}_gbs"] == res[f"{k}_gbs"]]
    if not cands:
        raise RuntimeError(f"no triad could run: {res}")
    res["bound_gbs"], res["bound_by"] = max(cands)
    return res


def measure_triad_gbs(n: int = TRIAD_N) -> float:
    """Machine bandwidth bound, GB/s (1e9 B/s): the better of the Dr.Jit and numpy fused triads.

    Returns the value the harness measured (``USDFIRE_BENCH_TRIAD_GBS``) when set.
    """
    env = os.environ.get(TRIAD_ENV)
    if env:
        try:
            v = float(env)
            if v > 0:
                return v
        except ValueError:
            pass
    return float(measure_triad_all(n)["bound_gbs"])


class TriadProbe:
    """A resident Dr.Jit triad that re-measures the bound between kernel blocks.

    The shared machines' memory bandwidth drifts by ±30 % within seconds (other
    tenants), so a bound measured once, a minute before the kernel, can be far
    from the bandwidth the kernel actually had. :func:`interleaved_fraction`
    measures this probe right before each timed block instead. It holds
    ``3·n`` float32 (768 MiB at the default n); the arrays exceed the L3, so
    each pass streams from memory as the STREAM triad does.
    """

    def __init__(self, n: int = TRIAD_N) -> None:
        from usdfire.backend import Float, dr
        self._dr = dr
        self.n = int(n)
        self.b = dr.arange(Float, self.n) * 1e-9
        self.c = dr.full(Float, 2.0, self.n) + self.b
        self.s = dr.opaque(Float, 1.5)
        dr.eval(self.b, self.c)
        self.gbs()                       # compile + first touch

    def gbs(self, passes: int = 2) -> float:
        """Best of ``passes`` triad passes now, GB/s (12 B per element)."""
        dr = self._dr
        best = float("inf")
        for _ in range(max(1, passes)):
            dr.sync_thread()
            t0 = time.perf_counter()
            a = dr.fma(self.s, self.c, self.b)
            dr.eval(a)
            dr.sync_thread()
            best = min(best, time.perf_counter() - t0)
            del a
        return TRIAD_BYTES_PER_ELEM * self.n / best / 1e9


def interleaved_fraction(run_block: Callable[[], object], bytes_per_block: float,
                         rounds: int = 9, probe: "TriadProbe | None" = None) -> dict:
    """Fraction of the bound with the bound re-measured next to every timed block.

    Each of ``rounds`` rounds measures the triad (:class:`TriadProbe`, best of
    2 passes) and then times one call of ``run_block`` (which must finish its
    work: ``dr.eval`` + ``dr.sync_thread``); the round's fraction is
    ``bytes_per_block / t / triad``. Returns ``{"fraction"`` (median over
    rounds), ``"fractions"`` (each round), ``"q25"``, ``"q75"``,
    ``"seconds"`` (median block time), ``"triad_gbs"`` (median triad)``}``.
    ``run_block`` is called once first as a warm-up (compile, first touch).
    """
    return interleaved_fractions({"block": (run_block, bytes_per_block)}, rounds, probe)["block"]


def interleaved_fractions(blocks: "dict[str, tuple[Callable[[], object], float]]",
                          rounds: int = 9, probe: "TriadProbe | None" = None) -> dict:
    """:func:`interleaved_fraction` for several kernels, taken in turn within each round.

    ``blocks`` maps a name to ``(run_block, bytes_per_block)``. Every round
    runs each block once, each right after its own triad measurement, so all
    kernels share the same stretch of the machine's drifting bandwidth and the
    same mix of reused buffers (Dr.Jit's allocator hands a kernel's outputs the
    pages another one just freed; the same kernel on fresh pages can differ by
    15 % here). Rows measured one after another, each on its own pages, do
    not compare as well. Returns ``{name: result}`` with the keys of
    :func:`interleaved_fraction`.
    """
    import numpy as np
    probe = probe if probe is not None else TriadProbe()
    for run_block, _ in blocks.values():
        run_block()
    fr = {k: [] for k in blocks}
    secs = {k: [] for k in blocks}
    tri = {k: [] for k in blocks}
    for _ in range(max(1, rounds)):
        for name, (run_block, nbytes) in blocks.items():
            g = probe.gbs()
            dr_sync()
            t0 = time.perf_counter()
            run_block()
            dr_sync()
            sec = time.perf_counter() - t0
            fr[name].append(nbytes / sec / 1e9 / g)
            secs[name].append(sec)
            tri[name].append(g)
    return {k: {"fraction": float(np.median(fr[k])), "fractions": [round(float(f), 3) for f in fr[k]],
                "q25": float(np.percentile(fr[k], 25)), "q75": float(np.percentile(fr[k], 75)),
                "seconds": float(np.median(secs[k])), "triad_gbs": float(np.median(tri[k]))}
            for k in blocks}


def bound_fraction(items_per_s: float, bytes_per_item: float, bound_gbs: float | None = None) -> float:
    """Achieved bytes/s over the triad bound: ``items_per_s · bytes_per_item / bound``."""
    bound = measure_triad_gbs() if bound_gbs is None else bound_gbs
    return items_per_s * bytes_per_item / (bound * 1e9)


# --------------------------------------------------------------------------- machine
def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _mem_total_gb() -> float:
    kb = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemTotal:"):
                    kb = float(line.split()[1])
    except OSError:
        pass
    return kb / 2 ** 20 if kb else float("nan")


def _version(mod: str) -> str:
    try:
        from importlib.metadata import version
        return version(mod)
    except Exception:
        return "not installed"


def _gpu_name() -> str | None:
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=name,memory.total", "--format=csv,noheader"],
                             capture_output=True, text=True, timeout=10)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip().splitlines()[0]
    except Exception:
        pass
    return None


def loadavg() -> tuple[float, float, float]:
    try:
        return os.getloadavg()
    except OSError:
        return (float("nan"),) * 3


def machine_info() -> dict:
    """Facts that make a result reproducible: CPU, cores, memory, versions, backend, load."""
    from usdfire.backend import BACKEND, dr
    try:
        cores_avail = len(os.sched_getaffinity(0))
    except AttributeError:
        cores_avail = os.cpu_count()
    info = {
        "cpu": _cpu_model(),
        "logical_cpus": os.cpu_count(),
        "cpus_available": cores_avail,
        "mem_total_gb": round(_mem_total_gb(), 1),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "numpy": _version("numpy"),
        "drjit": _version("drjit"),
        "mitsuba": _version("mitsuba"),
        "backend": BACKEND,
        "drjit_threads": int(dr.thread_count()) if hasattr(dr, "thread_count") else None,
        "gpu": _gpu_name() if BACKEND == "cuda" else None,
        "peers": {p: _version(p) for p in ("phiflow", "taichi", "lbmpy", "pystencils", "scikit-image")},
        "loadavg": loadavg(),
        "time": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }
    try:
        info["git"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                     text=True, timeout=5).stdout.strip()
    except Exception:
        info["git"] = ""
    return info


def print_rows(rows: list[dict]) -> None:
    """One JSON line per row (what ``python -m bench.<module>`` prints)."""
    for r in rows:
        print(json.dumps(r, default=float))


DEADLINE_ENV = "USDFIRE_BENCH_DEADLINE"


def time_left() -> float:
    """Seconds until the harness kills this module (``USDFIRE_BENCH_DEADLINE``, epoch s); inf if unset.

    Modules with several cases check it before a costly case and emit a
    skipped row instead, so a slow case cannot take the finished rows down with it.
    """
    try:
        return float(os.environ[DEADLINE_ENV]) - time.time()
    except (KeyError, ValueError):
        return float("inf")


def skipped_row(kernel: str, size: str, need_s: float, **extra) -> dict:
    return dict({"kernel": kernel, "size": size, "throughput": None, "unit": "", "status": "failed",
                 "notes": f"skipped: needs ~{need_s:.0f}s, {time_left():.0f}s left in the module's limit"},
                **extra)


def by_design_skip(kernel: str, why: str, **extra) -> dict:
    """A row saying that a module does not run under ``python -m bench`` by design
    (it needs an argument the harness has no way to give); it does not fail the run."""
    return dict({"kernel": kernel, "size": "", "throughput": None, "unit": "", "status": "skipped",
                 "notes": f"skipped: {why}"}, **extra)
