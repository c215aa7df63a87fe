"""Farm benchmark: frames per minute of the burning-sphere example at the
demo's settings (480x270, 16 spp, frames 24, 47, 70, 93), rendered serially in
this process and on an embedded ``local:2`` Dask cluster, in one run and
interleaved in rounds of two frames (serial, then the cluster on the same two
frames, one per worker) so both see the same machine; the four frames twice in
a full run, as far as the harness's time limit allows; plus the scheduling cost
of one task.

Rows:

* ``farm_serial``   frames/min, in-process (Mitsuba/Dr.Jit on all cores);
* ``farm_local2``   frames/min on ``local:2`` (two worker processes, one
  renderer thread each); notes: the ratio to serial per round and the
  cluster's start-up time (not in the rate: it is paid once per job);
* ``farm_task_overhead`` tasks/s of no-op tasks through
  :func:`usdfire.farm.tasks.run_tasks` on the same cluster (submit all,
  collect all), and the median round trip of one task submitted alone: what
  the scheduler adds to every frame.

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


def run(quick: bool = False) -> list[dict]:
    from distributed import Client, LocalCluster

    from usdfire.render_job import make_job, render_frame_task
    from usdfire.farm.cluster import THREADS_ENV, local_worker_threads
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
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=40, env={THREADS_ENV: str(local_worker_threads(2))})
        client = Client(cluster)
        startup = time.perf_counter() - t0
        try:
            warm = make_job(str(layer), str(tmp / "warmc.####.png"), 1, (32, 18))
            for addr in client.scheduler_info()["workers"]:
                client.submit(render_frame_task, warm, frames[0], workers=[addr], pure=False).result()
            # rounds of two frames (one per worker): serial, then the cluster on the same
            # frames; full: the four demo frames twice, as far as the module's time allows
            pairs = [frames[i:i + 2] for i in range(0, len(frames), 2)]
            plan = pairs[:1] if quick else pairs * 2
            serial, farm, done = [], [], 0
            for r, pair in enumerate(plan):
                if r and time_left() < 1.5 * (serial[-1] + farm[-1]) + 30:
                    break
                serial.append(_render(job, pair, tmp / f"serial{r}"))
                farm.append(_render(job, pair, tmp / f"local2_{r}", client))
                done += len(pair)
            rate, latency = _overhead(client)
        finally:
            client.close()
            cluster.close()
    s_tot, f_tot = sum(serial), sum(farm)
    ratios = [s / f for s, f in zip(serial, farm)]
    per_round = ", ".join(f"{x:.2f}" for x in ratios)
    return [
        {"kernel": "farm_serial", "size": size, "throughput": 60.0 * done / s_tot, "unit": "frames/min",
         "seconds": s_tot / done, "bound_fraction": None,
         "notes": f"in-process, all cores; {done} frames in {len(serial)} rounds of 2"},
        {"kernel": "farm_local2", "size": size, "throughput": 60.0 * done / f_tot, "unit": "frames/min",
         "seconds": f_tot / done, "bound_fraction": None,
         "notes": f"LocalCluster 2 workers x 1 thread; local2/serial {s_tot / f_tot:.2f} overall, per round "
                  f"{per_round} (interleaved); cluster start {startup:.1f} s once per job, not in the rate"},
        {"kernel": "farm_task_overhead", "size": "400 no-op tasks, local:2", "throughput": rate,
         "unit": "tasks/s", "seconds": 1.0 / rate, "bound_fraction": None,
         "notes": f"round trip of one task alone {latency * 1e3:.1f} ms"},
    ]


if __name__ == "__main__":
    print_rows(run(quick="--quick" in sys.argv))
