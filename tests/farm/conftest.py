"""Farm fixtures: a simulated studio-style shot, and real Dask clusters started
by hand from the venv's ``dask`` command on 127.0.0.1, with bounded waits and
cleaned up afterwards: a plain one (``dask scheduler`` + two ``dask worker``
processes) and a TLS one (certificates of a CA made by the test)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from certs import CA  # noqa: E402
from studio_shot import write_shot  # noqa: E402

#: the ``dask`` command of this interpreter (as ``python -m dask``: also where the script is not installed)
DASK = [sys.executable, "-m", "dask"]
TINY = ["--spp", "1", "--resolution", "48x27"]


@pytest.fixture(scope="session")
def shot(tmp_path_factory):
    """(shot.usda, simulated fire.usda) of the studio-style plank, frames 1..24."""
    from usdfire.sim import simulate_to_layer

    folder = tmp_path_factory.mktemp("shot")
    path = write_shot(folder)
    out, _ = simulate_to_layer(path, folder / "out" / "fire.usda", progress=False)
    return path, out


FRAMES = (17, 24)


def frame_files(folder: Path) -> dict[int, Path]:
    """Frame number -> path of the ``f.####.png`` files in ``folder``."""
    return {int(p.name.split(".")[1]): p for p in sorted(folder.glob("f.*.png"))}


@pytest.fixture(scope="session")
def serial_frames(shot, tmp_path_factory):
    """Frames 17..24 rendered in this process, the reference for the clusters."""
    from usdfire.render_job import render_main

    out = tmp_path_factory.mktemp("serial")
    assert render_main(str(shot[1]), str(out / "f.####.png"), FRAMES, 1, (48, 27), None,
                       progress=False) == 0
    files = frame_files(out)
    assert sorted(files) == list(range(FRAMES[0], FRAMES[1] + 1))
    return files


def assert_same_images(got: dict[int, Path], ref: dict[int, Path]) -> None:
    """Bitwise-equal PNGs. The sampler is seeded by the frame number only, and
    each frame is one Mitsuba kernel whose result does not depend on the
    process or the thread count, so no tolerance is needed."""
    import numpy as np

    from usdfire.render.frame import load_png

    for f, p in got.items():
        a, b = load_png(str(p)), load_png(str(ref[f]))
        assert a.shape == b.shape
        assert np.array_equal(a, b), f"frame {f}: {np.abs(a.astype(int) - b).max()} max difference"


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


def _start_cluster(work: Path, sched_args: list[str], worker_args: list[str], security=None,
                   n_workers: int = 2):
    """Start ``dask scheduler`` and ``n_workers`` ``dask worker`` processes on
    127.0.0.1 (bounded waits); returns (address, processes)."""
    from distributed import Client

    sched_file = work / "scheduler.json"
    common = dict(cwd=str(work), start_new_session=True, stdout=subprocess.DEVNULL,
                  stderr=open(work / "dask.log", "ab"))
    procs = [subprocess.Popen([*DASK, "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sched_file), *sched_args], **common)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists():
            if time.monotonic() > deadline or procs[0].poll() is not None:
                raise RuntimeError(f"dask scheduler did not start: {(work / 'dask.log').read_text()[-2000:]}")
            time.sleep(0.2)
        for i in range(n_workers):
            procs.append(subprocess.Popen(
                [*DASK, "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                 "--nworkers", "1", "--host", "127.0.0.1", "--no-dashboard", "--name", f"w{i}",
                 "--local-directory", str(work / f"w{i}"), *worker_args], **common))
        with Client(scheduler_file=str(sched_file), timeout=30, security=security) as c:
            c.wait_for_workers(n_workers, timeout=90)
            address = c.scheduler.address
    except BaseException:
        _stop(procs)
        raise
    return address, procs


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A scheduler and two one-thread workers as separate processes; yields its address."""
    address, procs = _start_cluster(tmp_path_factory.mktemp("dask"), [], [])
    try:
        yield address
    finally:
        _stop(procs)


@dataclass
class TlsFarm:
    """A TLS scheduler + worker started by hand, and the files a client may hold."""

    address: str
    ca: CA                      # the farm's CA
    client: tuple[Path, Path]   # (cert, key) signed by the farm's CA
    folder: Path

    def config(self, ca_file=None, cert=None, key=None) -> dict:
        """Dask configuration of a client: the farm's files unless others are given."""
        return {"distributed.comm.tls.ca-file": str(ca_file or self.ca.ca_file),
                "distributed.comm.tls.client.cert": str(cert or self.client[0]),
                "distributed.comm.tls.client.key": str(key or self.client[1])}


@pytest.fixture(scope="module")
def tls_farm(tmp_path_factory):
    """``dask scheduler --protocol tls`` and one ``dask worker`` with certificates
    of a CA made here; every comm of the farm is TLS with both sides verified."""
    from distributed import Security

    work = tmp_path_factory.mktemp("tlsfarm")
    ca = CA(work / "pki", "farm-ca")
    s_cert, s_key = ca.leaf("scheduler")
    w_cert, w_key = ca.leaf("worker")
    client = ca.leaf("client")
    tls = ["--tls-ca-file", str(ca.ca_file)]
    sec = Security(tls_ca_file=str(ca.ca_file), tls_client_cert=str(client[0]),
                   tls_client_key=str(client[1]), require_encryption=True)
    address, procs = _start_cluster(
        work, ["--protocol", "tls", *tls, "--tls-cert", str(s_cert), "--tls-key", str(s_key)],
        [*tls, "--tls-cert", str(w_cert), "--tls-key", str(w_key)], security=sec, n_workers=1)
    try:
        assert address.startswith("tls://127.0.0.1:")
        yield TlsFarm(address, ca, client, work)
    finally:
        _stop(procs)
