"""Frames and wedges on real Dask clusters: the embedded ``local:2`` and a
scheduler plus two workers started by hand (see conftest.py).

Renders are tiny (48x27, 1 spp) so this file adds seconds, not minutes.
"""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import TINY
from pxr import Sdf, Usd

from usdfire.render_job import frame_tasks, make_job, render_main
from usdfire.render.frame import load_png
from usdfire import cli
from usdfire.farm.tasks import run_tasks

FRAMES = (17, 24)


def _files(folder: Path) -> dict[int, Path]:
    return {int(p.name.split(".")[1]): p for p in sorted(folder.glob("f.*.png"))}


@pytest.fixture(scope="module")
def serial_frames(shot, tmp_path_factory):
    """Frames 17..24 rendered in this process, the reference for the clusters."""
    out = tmp_path_factory.mktemp("serial")
    assert render_main(str(shot[1]), str(out / "f.####.png"), FRAMES, 1, (48, 27), None,
                       progress=False) == 0
    files = _files(out)
    assert sorted(files) == list(range(FRAMES[0], FRAMES[1] + 1))
    return files


def _assert_same_images(got: dict[int, Path], ref: dict[int, Path]) -> None:
    """Bitwise-equal PNGs. The sampler is seeded by the frame number only, and
    each frame is one Mitsuba kernel whose result does not depend on the
    process or the thread count, so no tolerance is needed."""
    for f, p in got.items():
        a, b = load_png(str(p)), load_png(str(ref[f]))
        assert a.shape == b.shape
        assert np.array_equal(a, b), f"frame {f}: {np.abs(a.astype(int) - b).max()} max difference"


def test_local_cluster_frames_equal_serial_frames(shot, serial_frames, tmp_path):
    out = tmp_path / "f.####.png"
    rc = cli.main(["render", str(shot[1]), "-o", str(out), "--frames", "21:24", *TINY,
                   "--scheduler", "local:2"])
    assert rc == 0
    got = _files(tmp_path)
    assert sorted(got) == [21, 22, 23, 24]
    _assert_same_images(got, serial_frames)
    assert not list(tmp_path.glob(".*")), "temporary files left behind"


def test_hand_started_cluster_opens_stage_once_per_worker(shot, serial_frames, dask_cluster, tmp_path):
    from distributed import Client

    job = make_job(str(shot[1]), str(tmp_path / "f.####.png"), 1, (48, 27))
    with Client(dask_cluster, timeout=30) as client:
        outcomes = run_tasks(frame_tasks(job, list(range(FRAMES[0], FRAMES[1] + 1))), client=client,
                             progress=False)
    assert all(o.ok for o in outcomes), [o.error for o in outcomes if not o.ok]
    workers = {o.worker for o in outcomes}
    assert len(outcomes) > len(workers)           # some worker rendered several frames ...
    assert {o.value["stage_opens"] for o in outcomes} == {1}   # ... from one opening of the stage
    _assert_same_images(_files(tmp_path), serial_frames)


def _worker_pids(client) -> dict[str, int]:
    return client.run(os.getpid)


def test_worker_killed_mid_job_still_gives_every_frame(shot, serial_frames, dask_cluster, tmp_path):
    """The CLI renders on the hand-started cluster; meanwhile a worker that has a
    frame in flight is killed by PID. The job must end with every frame, exit 0."""
    from distributed import Client

    out = tmp_path / "f.####.png"
    cmd = [sys.executable, "-m", "usdfire.cli", "render", str(shot[1]), "-o", str(out),
           "--frames", f"{FRAMES[0]}:{FRAMES[1]}", *TINY, "--scheduler", dask_cluster]
    killed = {}
    with Client(dask_cluster, timeout=30) as client:
        n_before = len(client.scheduler_info()["workers"])
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while not killed and time.monotonic() < deadline and proc.poll() is None:
            busy = {w: ks for w, ks in client.processing().items()
                    if any("frame" in str(k) for k in ks)}
            if busy and len(_files(tmp_path)) < FRAMES[1] - FRAMES[0]:
                addr = sorted(busy)[0]
                pid = _worker_pids(client)[addr]
                os.kill(pid, signal.SIGKILL)
                killed = {"addr": addr, "pid": pid, "keys": list(busy[addr]),
                          "done_before": len(_files(tmp_path))}
            time.sleep(0.02)
        stdout, stderr = proc.communicate(timeout=180)
        client.wait_for_workers(n_before, timeout=60)    # the nanny restarts it for later tests
    assert killed, f"no frame was ever seen in flight; stderr: {stderr[-2000:]}"
    assert proc.returncode == 0, stderr[-3000:]
    got = _files(tmp_path)
    assert sorted(got) == list(range(FRAMES[0], FRAMES[1] + 1)), (killed, stderr[-2000:])
    _assert_same_images(got, serial_frames)


def test_rerun_renders_only_the_deleted_frames(shot, dask_cluster, tmp_path, capsys):
    out = str(tmp_path / "f.####.png")
    args = ["render", str(shot[1]), "-o", out, "--frames", "21:24", *TINY, "--scheduler", dask_cluster]
    assert cli.main(args) == 0
    files = _files(tmp_path)
    assert len(files) == 4
    for f in (22, 23):
        files[f].unlink()
    # a killed write of frame 22 left its temporary: not a frame, removed by the rerun
    stale = tmp_path / ".f.0022.tmp999-abcdef.png"
    stale.write_bytes(b"\x89PNG truncated")
    before = {f: p.stat().st_mtime_ns for f, p in files.items() if f not in (22, 23)}
    time.sleep(0.05)
    capsys.readouterr()
    assert cli.main(args) == 0
    assert "2 of 4 frame(s) already written, skipped" in capsys.readouterr().err
    after = _files(tmp_path)
    assert sorted(after) == [21, 22, 23, 24] and not stale.exists()
    assert {f: after[f].stat().st_mtime_ns for f in before} == before
    assert all(after[f].stat().st_mtime_ns > max(before.values()) for f in (22, 23))
    assert load_png(str(after[22])).shape == (27, 48, 3)
    # --overwrite renders all of them again
    assert cli.main(args + ["--overwrite"]) == 0
    assert all(p.stat().st_mtime_ns > before.get(f, 0) for f, p in _files(tmp_path).items())


def _burnt_fraction(layer: Path) -> float:
    stage = Usd.Stage.Open(str(layer))
    t = np.array(stage.GetPrimAtPath("/World/Set/Plank/geo/Render")
                 .GetAttribute("primvars:fire:ignitionTime").Get())
    return float(np.isfinite(t).mean())


def test_wedge_over_spread_speed_on_the_cluster(shot, dask_cluster, tmp_path):
    out = tmp_path / "wedges"
    rc = cli.main(["wedge", str(shot[0]), "--vary", "fire:spread:speed=0.2,0.6", "-o", str(out),
                   "--render", "--frames", "23:24", *TINY, "--scheduler", dask_cluster, "-q"])
    assert rc == 0
    rows = list(csv.DictReader(open(out / "wedges.csv")))
    assert [r["fire:spread:speed"] for r in rows] == ["0.2", "0.6"]
    assert all(r["status"] == "ok" and float(r["seconds"]) > 0 and r["frames"] == "2" for r in rows)
    slow, fast = (out / r["layer"] for r in rows)
    assert slow.is_file() and fast.is_file()
    b_slow, b_fast = _burnt_fraction(slow), _burnt_fraction(fast)
    assert 0 < b_slow < b_fast, (b_slow, b_fast)
    # the wedge layer holds only the varied opinion, over the input
    wl = Sdf.Layer.FindOrOpen(str(slow.parent / "wedge.usda"))
    specs = []
    wl.Traverse("/", lambda p: specs.append(p) if p.IsPropertyPath() else None)
    assert [str(p) for p in specs] == ["/World/Fire.fire:spread:speed"]
    assert wl.GetPrimAtPath("/World/Fire").specifier == Sdf.SpecifierOver
    assert Usd.Stage.Open(wl).GetPrimAtPath("/World/Fire").GetAttribute("fire:spread:speed").Get() \
        == pytest.approx(0.2)
    assert (slow.parent / "frames" / "frame.0024.png").is_file()
    sheet = load_png(str(out / "wedges.png"))
    assert sheet.shape[1] >= 2 * 48 and sheet.std() > 1
