"""Farm fixtures: a simulated studio-style shot, and a real Dask cluster started
by hand (``dask scheduler`` + two ``dask worker`` processes on 127.0.0.1) from
the venv's ``dask`` command, with bounded waits and cleaned up afterwards."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from studio_shot import write_shot  # noqa: E402

DASK = Path(sys.executable).with_name("dask")
TINY = ["--spp", "1", "--resolution", "48x27"]


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    """(shot.usda, simulated fire.usda) of the studio-style plank, frames 1..24."""
    from usdfire.sim import simulate_to_layer

    folder = tmp_path_factory.mktemp("shot")
    path = write_shot(folder)
    out, _ = simulate_to_layer(path, folder / "out" / "fire.usda", progress=False)
    return path, out


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + 15
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=5)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A scheduler and two one-thread workers as separate processes; yields its address."""
    from distributed import Client

    work = tmp_path_factory.mktemp("dask")
    sched_file = work / "scheduler.json"
    common = dict(cwd=str(work), start_new_session=True, stdout=subprocess.DEVNULL,
                  stderr=open(work / "dask.log", "ab"))
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sched_file)], **common)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists():
            if time.monotonic() > deadline or procs[0].poll() is not None:
                raise RuntimeError(f"dask scheduler did not start: {(work / 'dask.log').read_text()[-2000:]}")
            time.sleep(0.2)
        for i in range(2):
            procs.append(subprocess.Popen(
                [str(DASK), "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                 "--nworkers", "1", "--host", "127.0.0.1", "--no-dashboard", "--name", f"w{i}",
                 "--local-directory", str(work / f"w{i}")], **common))
        with Client(scheduler_file=str(sched_file), timeout=30) as c:
            c.wait_for_workers(2, timeout=90)
            address = c.scheduler.address
        yield address
    finally:
        _stop(procs)
