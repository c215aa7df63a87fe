"""The output layer and its cache folder are committed as one unit, by real processes.

``usdfire simulate`` runs as a subprocess; the test-only hook of
:mod:`usdfire.stage.layers` (``USDFIRE_TEST_PAUSE_AT``/``USDFIRE_TEST_PAUSE_FILE``)
stops it at each step of its commit, and the test kills it there by PID with
SIGKILL (the default suite kills on both sides of the switch; ``-m heavy``
at every step). Whatever the step, the output on disk must be either the previous run
whole or the new run whole (the layer and every .vdb file it names), and the
next run must clean up what the killed one left. Two runs onto one output: the
second is refused with a lock message and exit code 4, and the first finishes.
Modes follow the user's umask.
"""
from __future__ import annotations

import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import usdfire  # noqa: F401

import numpy as np
import pytest
from pxr import Sdf

from usd_helpers import add_vdb_volume, new_stage
from usdfire import exitcodes
from usdfire.model import Grid
from usdfire.stage.author import add_ignition, add_simulation, apply_fuel
from usdfire.stage.layers import PAUSE_STEPS, RUN_MARKER, OutputLayer
from usdfire.stage.read import open_stage, stage_info
from usdfire.stage.vdb import write_vdb
from usdfire.stage.write import UsdSink

REPO = Path(__file__).resolve().parents[2]
OUT = "out/fire.usd"


def _scene(root: Path) -> Path:
    """A burning 8³ log (Voxel on Fire, 3 frames): a run writes a few .vdb files fast."""
    root.mkdir(parents=True, exist_ok=True)
    stage = new_stage(root / "scene.usda")
    stage.SetEndTimeCode(3)
    d = np.zeros((8, 8, 8), np.float32)
    d[2:6, 2:6, 2:6] = 1.0
    write_vdb(root / "log.vdb", {"density": Grid(data=d, voxel_size=0.05, origin=np.zeros(3))})
    vol = add_vdb_volume(stage, "/World/Log", "./log.vdb")
    apply_fuel(vol.GetPrim(), burn_duration=0.5)
    add_ignition(stage, "/World/Ign", target="/World/Log", points=[(0.3, 0.2, 0.2)])
    add_simulation(stage, "/World/Fire", spread_speed=0.3, end_time=3, flames_enabled=False)
    stage.GetRootLayer().Save()
    return root / "scene.usda"


def _start(root: Path, pause_at: str | None = None, umask: int = 0o022) -> tuple[subprocess.Popen, Path]:
    flag = root / f"paused.{pause_at}"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    if pause_at:
        env.update(USDFIRE_TEST_PAUSE_AT=pause_at, USDFIRE_TEST_PAUSE_FILE=str(flag))
    proc = subprocess.Popen([sys.executable, "-m", "usdfire.cli", "simulate", "scene.usda", "-o", OUT, "-q"],
                            cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: os.umask(umask))
    return proc, flag


def _wait_for(flag: Path, proc: subprocess.Popen, timeout: float = 180.0) -> None:
    t0 = time.monotonic()
    while not flag.exists():
        if proc.poll() is not None:
            raise AssertionError(f"exited {proc.returncode} before pausing: {proc.stderr.read()}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            raise AssertionError(f"never reached {flag.name}")
        time.sleep(0.02)


def whole_output(root: Path) -> str:
    """The cache folder of the output on disk, after checking that the layer and every
    file it names are there (read fresh from disk, not from USD's layer registry)."""
    layer_path = root / OUT
    layer = Sdf.Layer.OpenAsAnonymous(str(layer_path))
    assert layer is not None, "no readable output layer"
    folder = layer.customLayerData["usdfire:cacheFolder"]
    named = []

    def visit(path):
        spec = layer.GetObjectAtPath(path)
        if isinstance(spec, Sdf.AttributeSpec) and spec.name == "filePath":
            for t in layer.ListTimeSamplesForPath(path):
                named.append(layer.QueryTimeSample(path, t).path)
            if spec.default is not None:
                named.append(spec.default.path)

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    assert named, "the layer names no .vdb file"
    for asset in named:
        assert asset.startswith(f"./{folder}/"), asset
        assert (layer_path.parent / asset).is_file(), f"{asset} named by the layer is missing"
    assert (layer_path.parent / folder / RUN_MARKER).is_file()
    return folder


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """A scene with a committed output (the "previous run"), written under umask 027."""
    root = tmp_path_factory.mktemp("prev")
    _scene(root)
    proc, _ = _start(root, umask=0o027)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    return root, whole_output(root)


def _copy(previous, dst: Path) -> Path:
    shutil.copytree(previous[0], dst)
    return dst


def test_modes_follow_the_umask(previous, tmp_path):
    root, folder = previous
    mode = lambda p: stat.S_IMODE(p.stat().st_mode)          # noqa: E731
    assert mode(root / "out") == 0o750 and mode(root / "out" / folder) == 0o750
    assert mode(root / OUT) == 0o640
    assert {mode(f) for f in (root / "out" / folder).iterdir()} == {0o640}
    # not mkdtemp's 0700: another account of the group (a farm node) reads the caches


def _kill_at(steps, previous, tmp_path):
    """Kill a run at each of ``steps`` (all runs at once, one copy of the scene each), check
    that one output is whole, then rerun onto each and check that only its output is left."""
    old_folder = previous[1]
    roots = {step: _copy(previous, tmp_path / step) for step in steps}
    # legacy temporaries of killed usdfire 0.1 runs, in one of them
    first = roots[steps[0]] / "out"
    (first / ".fire_vdb.k3j2l1").mkdir()
    (first / ".fire.tmp4242.usd").write_text("half a layer")
    runs = {step: _start(root, pause_at=step) for step, root in roots.items()}
    for step, (proc, flag) in runs.items():
        _wait_for(flag, proc)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        assert proc.returncode == -signal.SIGKILL
    for step, root in roots.items():
        folder = whole_output(root)
        if PAUSE_STEPS.index(step) < PAUSE_STEPS.index("layer-replaced"):
            assert folder == old_folder, f"killed at {step}: the previous output must stand"
        else:
            assert folder != old_folder, f"killed at {step}: the new output must stand"
    # the next run onto each: succeeds (no stale lock), leaves only its own output
    reruns = {step: _start(root)[0] for step, root in roots.items()}
    for step, proc in reruns.items():
        assert proc.wait(timeout=300) == 0, (step, proc.stderr.read())
    for step, root in roots.items():
        folder = whole_output(root)
        left = sorted(p.name for p in (root / "out").iterdir())
        assert left == sorted([folder, "fire.usd"]), (step, left)


def test_killed_on_either_side_of_the_switch_leaves_one_output_whole(previous, tmp_path):
    _kill_at(["layer-written", "layer-replaced"], previous, tmp_path)


@pytest.mark.heavy
def test_killed_at_every_step_of_the_commit_leaves_one_output_whole(previous, tmp_path):
    _kill_at(list(PAUSE_STEPS), previous, tmp_path)


def test_two_runs_onto_one_output_one_wins_the_other_is_refused(previous, tmp_path):
    root = _copy(previous, tmp_path / "race")
    first, flag = _start(root, pause_at="layer-written")       # holds the lock, mid-commit
    _wait_for(flag, first)
    second, _ = _start(root)
    out, err = second.communicate(timeout=300)
    assert second.returncode == exitcodes.OUTPUT_BUSY
    assert "another usdfire run is writing this output" in err and f"pid {first.pid}" in err
    assert whole_output(root) == previous[1]                   # untouched by the refused run
    flag.unlink()                                              # let the first one finish
    assert first.wait(timeout=300) == 0, first.stderr.read()
    folder = whole_output(root)
    assert folder != previous[1] and str(first.pid) in folder
    assert sorted(p.name for p in (root / "out").iterdir()) == sorted([folder, "fire.usd"])


def test_only_this_outputs_stale_folders_are_removed_never_one_holding_an_input(fire_stage, tmp_path):
    out_dir = tmp_path
    kept = out_dir / "fire_vdb.20200101T000000-1-abcd"
    kept.mkdir()
    (kept / RUN_MARKER).write_text("usdfire 0.1.0 run 1 for fire.usda\n")
    write_vdb(kept / "wind.vdb", {"vel": Grid(data=np.zeros((2, 2, 2, 3), np.float32), voxel_size=1.0,
                                              origin=np.zeros(3))})
    gone = out_dir / "fire_vdb.20200101T000000-2-abcd"
    gone.mkdir()
    (gone / RUN_MARKER).write_text("usdfire 0.1.0 run 2 for fire.usda\n")
    not_ours = out_dir / "fire_vdb.notes"                        # no marker: not ours
    not_ours.mkdir()
    sibling = out_dir / "fire_vdb.20200101T000000-3-abcd"       # fire.usd's, beside fire.usda
    sibling.mkdir()
    (sibling / RUN_MARKER).write_text("usdfire 0.1.0 run 3 for fire.usd\n")
    out = OutputLayer(out_dir / "fire.usda", fire_stage, stage_info(open_stage(fire_stage)),
                      keep=[kept / "wind.vdb"])
    UsdSink(out).volume("Smoke", 1, {"density": Grid(data=np.ones((2, 2, 2), np.float32), voxel_size=1.0,
                                                     origin=np.zeros(3))})
    out.commit()
    assert kept.is_dir() and not gone.exists() and not_ours.is_dir() and sibling.is_dir()
