"""Farm benchmark: frames per minute of the burning-sphere example at the
demo's settings (480x270, 16 spp, frames 24, 47, 70, 93), rendered serially in
this process and on an embedded ``local:2`` Dask cluster, in one run and
interleaved in rounds of two frames (serial, then the cluster on the same two
frames, one per worker) so both see the same machine; the four frames twice in
a full run, as far as the harness's time limit allows; plus the scheduling cost
of one task.

Rows:

* ``farm_serial``   frames/min, in-process (Mitsuba/Dr.Jit on all cores);
* ``farm_local2``   frames/min on ``local:2`` as ``--scheduler local:2``
  starts it (:func:`usdfire.farm.cluster.start_local`: two worker processes,
  one renderer thread each, TLS with per-run certificates on 127.0.0.1);
  notes: the ratio to serial and to the plain-TCP reference per round, and
  the cluster's start-up time (not in the rate: it is paid once per job);
* ``farm_local2_tcp`` reference: the same cluster on plain TCP without
  certificates (what ``local:2`` was before TLS), in the same rounds, so the
  cost of TLS is read from one run;
* ``farm_task_overhead`` tasks/s of no-op tasks through
  :func:`usdfire.farm.tasks.run_tasks` on the TLS cluster (submit all,
  collect all), and the median round trip of one task submitted alone: what
  the scheduler adds to every frame; the plain-TCP numbers in the notes.

On N farm machines each rendering one frame at a time the job takes about
``ceil(F / N) * (t_frame + t_task)``; the scheduler stops being negligible only
when ``t_frame / t_task`` approaches N. See bench/RESULTS.md.

Run: ``.venv/bin/python -m bench.bench_farm [--quick]``.
"""
from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from bench.common import print_rows, time_left

ROOT = Path(__file__).resolve().parents[1]
DEMO = {"resolution": (480, 270), "spp": 16, "frames": [24, 47, 70, 93]}


def _render(job_factory, frames, out: Path, client=None) -> float:
    from usdfire.render_job import frame_tasks
    from usdfire.farm.tasks import run_tasks

    job = job_factory(str(out / "frame.####.png"))
    t0 = time.perf_counter()
    outs = run_tasks(frame_tasks(job, frames), client=client, progress=False)
    dt = time.perf_counter() - t0
    bad = [o for o in outs if not o.ok]
    if bad:
        raise RuntimeError(f"{bad[0].key}: {bad[0].error}")
    return dt


def _overhead(client, n: int = 400, singles: int = 30) -> tuple[float, float]:
    """(tasks/s of ``n`` no-op tasks submitted together, median seconds of one round trip)."""
    from usdfire.farm.tasks import Task, run_tasks

    tasks = [Task(f"noop {i}", int, (i,)) for i in range(n)]
    run_tasks(tasks[:20], client=client, progress=False)          # warm
    t0 = time.perf_counter()
    run_tasks(tasks, client=client, progress=False)
    rate = n / (time.perf_counter() - t0)
    lat = []
    for i in range(singles):
        t0 = time.perf_counter()
        run_tasks([Task(f"single {i}", int, (i,))], client=client, progress=False)
        lat.append(time.perf_counter() - t0)
    return rate, statistics.median(lat)


def _start_tls():
    """The cluster ``--scheduler local:2`` starts (TLS, per-run certificates, 127.0.0.1)."""
    from distributed import Client

    from usdfire.farm.cluster import start_local

    cluster = start_local(2)
    return cluster, Client(cluster, security=cluster.security)


def _start_tcp():
    """Reference: the embedded cluster as it was before TLS (plain TCP, no certificates)."""
    from distributed import Client, LocalCluster

    from usdfire.farm.cluster import THREADS_ENV, local_worker_threads

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=40, env={THREADS_ENV: str(local_worker_threads(2))})
    return cluster, Client(cluster)


def run(quick: bool = False) -> list[dict]:
    from usdfire.render_job import make_job, render_frame_task
    from usdfire.sim import simulate_to_layer

    frames = DEMO["frames"]
    w, h = DEMO["resolution"]
    spp = DEMO["spp"]
    size = f"sphere, {w}x{h}, {spp} spp, frames {','.join(map(str, frames))}"
    with tempfile.TemporaryDirectory(prefix="usdfire-bench-farm-") as tmp:
        tmp = Path(tmp)
        layer, _ = simulate_to_layer(ROOT / "examples" / "sphere" / "scene.usda", tmp / "fire.usda",
                                     progress=False)

        def job(pattern):
            return make_job(str(layer), pattern, spp, (w, h))

        # warm the in-process renderer (variant, kernels) on a tiny frame
        render_frame_task(make_job(str(layer), str(tmp / "warm.####.png"), 1, (32, 18)), frames[0])
        clusters, startup = {}, {}
        try:
            for name, start in (("tls", _start_tls), ("tcp", _start_tcp)):
                t0 = time.perf_counter()
                clusters[name] = start()
                startup[name] = time.perf_counter() - t0
            warm = make_job(str(layer), str(tmp / "warmc.####.png"), 1, (32, 18))
            for _, client in clusters.values():
                for addr in client.scheduler_info()["workers"]:
                    client.submit(render_frame_task, warm, frames[0], workers=[addr], pure=False).result()
            # rounds of two frames (one per worker): serial, then both clusters on the same
            # frames, in turn first (so a drift in the machine's load favours neither);
            # full: the four demo frames twice, as far as the module's time allows
            pairs = [frames[i:i + 2] for i in range(0, len(frames), 2)]
            plan = pairs[:1] if quick else pairs * 2
            times = {"serial": [], "tls": [], "tcp": []}
            done = 0
            for r, pair in enumerate(plan):
                if r and time_left() < 1.5 * sum(t[-1] for t in times.values()) + 30:
                    break
                times["serial"].append(_render(job, pair, tmp / f"serial{r}"))
                for name in (("tls", "tcp") if r % 2 == 0 else ("tcp", "tls")):
                    times[name].append(_render(job, pair, tmp / f"{name}{r}", clusters[name][1]))
                done += len(pair)
            overhead = {name: _overhead(client) for name, (_, client) in clusters.items()}
        finally:
            for cluster, client in clusters.values():
                client.close()
                cluster.close()
    tot = {k: sum(v) for k, v in times.items()}
    per_round = {k: ", ".join(f"{s / f:.2f}" for s, f in zip(times["serial"], times[k])) for k in ("tls", "tcp")}
    tls_vs_tcp = ", ".join(f"{t / c:.2f}" for t, c in zip(times["tcp"], times["tls"]))
    (rate, latency), (rate_tcp, latency_tcp) = overhead["tls"], overhead["tcp"]
    rounds = f"{done} frames in {len(times['serial'])} rounds of 2"
    return [
        {"kernel": "farm_serial", "size": size, "throughput": 60.0 * done / tot["serial"], "unit": "frames/min",
         "seconds": tot["serial"] / done, "bound_fraction": None, "notes": f"in-process, all cores; {rounds}"},
        {"kernel": "farm_local2", "size": size, "throughput": 60.0 * done / tot["tls"], "unit": "frames/min",
         "seconds": tot["tls"] / done, "bound_fraction": None,
         "notes": f"--scheduler local:2 (TLS, per-run certificates, 127.0.0.1): 2 workers x 1 thread; "
                  f"local2/serial {tot['serial'] / tot['tls']:.2f} overall, per round {per_round['tls']}; "
                  f"TLS/plain-TCP speed {tot['tcp'] / tot['tls']:.2f} overall, per round {tls_vs_tcp} "
                  f"(interleaved); cluster start {startup['tls']:.1f} s once per job, not in the rate"},
        {"kernel": "farm_local2_tcp", "size": size, "throughput": 60.0 * done / tot["tcp"], "unit": "frames/min",
         "seconds": tot["tcp"] / done, "bound_fraction": None,
         "notes": f"reference: the same cluster on plain TCP without certificates (local:2 before TLS); "
                  f"local2_tcp/serial {tot['serial'] / tot['tcp']:.2f} overall, per round {per_round['tcp']}; "
                  f"cluster start {startup['tcp']:.1f} s"},
        {"kernel": "farm_task_overhead", "size": "400 no-op tasks, local:2", "throughput": rate,
         "unit": "tasks/s", "seconds": 1.0 / rate, "bound_fraction": None,
         "notes": f"TLS: round trip of one task alone {latency * 1e3:.1f} ms; plain TCP {rate_tcp:.0f} tasks/s, "
                  f"{latency_tcp * 1e3:.1f} ms"},
    ]


if __name__ == "__main__":
    print_rows(run(quick="--quick" in sys.argv))
