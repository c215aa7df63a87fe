"""Farm pieces without a cluster: scheduler specs, --vary parsing and typing,
atomic writes and resume, the worker stage cache, failures listed, wedge
errors before anything runs, the labelled sheet."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import TINY
from PIL import Image

from usdfire import cli
from usdfire.farm import worker_cache
from usdfire.farm.cluster import local_worker_threads, parse_scheduler
from usdfire.contact_sheet import contact_sheet
from usdfire.farm.frames import atomic_file, frames_to_render, stale_temps
from usdfire.farm.tasks import Task, run_tasks
from usdfire.farm.vary import parse_vary, parse_varies, product, split_values, wedge_name


def test_scheduler_specs():
    assert parse_scheduler("local:2").n_workers == 2
    s = parse_scheduler("tcp://10.0.0.5:8786")
    assert s.address == "tcp://10.0.0.5:8786" and not s.is_local
    for bad in ("local:0", "local", "localhost:8786", "tcp://", "2"):
        with pytest.raises(ValueError, match="--scheduler"):
            parse_scheduler(bad)
    assert local_worker_threads(2, cores=2) == 1 and local_worker_threads(4, cores=2) == 1
    assert local_worker_threads(2, cores=16) == 8


def test_vary_text_splits_outside_brackets_and_makes_a_product():
    assert split_values("(1,0,0), (0, 0,1)") == ["(1,0,0)", "(0, 0,1)"]
    assert split_values("[16,8,4],[12,6,3]") == ["[16,8,4]", "[12,6,3]"]
    v = parse_vary("fire:spread:speed=0.05,0.2")
    assert v.attr == "fire:spread:speed" and v.texts == ("0.05", "0.2")
    vs = parse_varies(["fire:spread:speed=0.05,0.2", "fire:seed=1,2,3"])
    combos = product(vs)
    assert len(combos) == 6 and combos[0] == {"fire:spread:speed": "0.05", "fire:seed": "1"}
    assert combos[-1] == {"fire:spread:speed": "0.2", "fire:seed": "3"}
    assert wedge_name(1, combos[1]) == "w01_spread.speed-0.05_seed-2"
    for bad in ("fire:spread:speed", "=1,2", "fire:seed=1,,2", "fire:seed=1,1", "a b=1", "x=(1,2"):
        with pytest.raises(ValueError):
            parse_vary(bad)
    with pytest.raises(ValueError, match="more than once"):
        parse_varies(["fire:seed=1", "fire:seed=2"])


def test_vary_values_typed_by_the_usd_attribute(shot):
    from pxr import Gf

    from usdfire.stage.problems import StageError
    from usdfire.stage.wedge_layer import typed_values

    sim, typed = typed_values(shot[0], None, {
        "fire:spread:speed": ["0.05", "1e-1"], "fire:seed": ["7"], "fire:flames:enabled": ["off"],
        "fire:fluid:resolution": ["(32, 16, 8)"], "fire:look:layerThresholds": ["[12, 6, 3]"],
        "fire:fluid:boundary": ["periodic"]})
    assert sim == "/World/Fire"
    assert typed["fire:spread:speed"] == [0.05, 0.1] and typed["fire:seed"] == [7]
    assert typed["fire:flames:enabled"] == [False]
    assert typed["fire:fluid:resolution"] == [Gf.Vec3i(32, 16, 8)]
    assert list(typed["fire:look:layerThresholds"][0]) == [12, 6, 3]
    with pytest.raises(StageError) as e:
        typed_values(shot[0], None, {"fire:spread:sped": ["1"], "fire:seed": ["1.5"],
                                     "fire:fluid:boundary": ["open"], "fire:flames:enabled": ["maybe"]})
    text = str(e.value)
    assert "/World/Fire.fire:spread:sped" in text and "did you mean fire:spread:speed" in text
    assert "'1.5' is not an integer" in text and "'open' is not one of" in text and "'maybe'" in text


def test_wedge_bad_request_fails_before_anything_is_written(shot, tmp_path, capsys):
    out = tmp_path / "w"
    for vary, needle in [("fire:spread:sped=1,2", "fire:spread:sped"),
                         ("fire:spread:speed=0.1,abc", "'abc'"),
                         ("fire:spread:speed=0.1,-2", "must be finite and in [0, 1000]")]:
        assert cli.main(["wedge", str(shot[0]), "--vary", vary, "-o", str(out), "-q"]) == 2
        err = capsys.readouterr().err
        assert needle in err and "/World/Fire" in err, err
        assert not out.exists()
    assert cli.main(["wedge", str(shot[0]), "--vary", "fire:seed=1", "-o", str(out),
                     "--scheduler", "nowhere"]) == 2
    assert "--scheduler 'nowhere'" in capsys.readouterr().err and not out.exists()


def test_serial_wedge_with_two_attributes(shot, tmp_path):
    out = tmp_path / "w"
    assert cli.main(["wedge", str(shot[0]), "--vary", "fire:seed=1,2", "--vary",
                     "fire:flames:enabled=false", "-o", str(out), "-q"]) == 0
    rows = (out / "wedges.csv").read_text().splitlines()
    assert rows[0].startswith("wedge,fire:seed,fire:flames:enabled,layer,status,seconds")
    assert len(rows) == 3 and all(",ok," in r for r in rows[1:])
    assert (out / "w01_seed-2_flames.enabled-false" / "fire.usda").is_file()


def test_atomic_file_and_resume(tmp_path):
    final = tmp_path / "f.0001.png"
    with pytest.raises(RuntimeError):
        with atomic_file(final) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("killed")
    assert not final.exists() and not list(tmp_path.iterdir())
    with atomic_file(final) as tmp:
        assert tmp.parent == final.parent and tmp.suffix == ".png" and tmp.name.startswith(".")
        tmp.write_bytes(b"whole")
    assert final.read_bytes() == b"whole" and list(tmp_path.iterdir()) == [final]
    (tmp_path / ".f.0002.tmp1-aaaaaa.png").write_bytes(b"trunc")   # a killed write of frame 2
    paths = {1: str(final), 2: str(tmp_path / "f.0002.png")}
    assert frames_to_render(paths) == [2]
    assert frames_to_render(paths, overwrite=True) == [1, 2]
    assert [p.name for p in stale_temps(paths[2])] == [".f.0002.tmp1-aaaaaa.png"]


def test_worker_cache_opens_once_and_reopens_a_changed_file(tmp_path):
    worker_cache.clear()
    p = tmp_path / "a.txt"
    p.write_text("one")
    opened = []
    opener = lambda path: opened.append(path) or open(path).read()  # noqa: E731
    assert worker_cache.cached_open(p, opener) == "one"
    assert worker_cache.cached_open(p, opener) == "one"
    assert worker_cache.opens(p) == 1
    p.write_text("two!")
    assert worker_cache.cached_open(p, opener) == "two!" and worker_cache.opens(p) == 2


def test_render_task_uses_the_cache_and_failures_are_listed(shot, tmp_path, capsys):
    from usdfire.render_job import frame_tasks, make_job

    worker_cache.clear()
    job = make_job(str(shot[1]), str(tmp_path / "f.####.png"), 1, (48, 27))
    outs = run_tasks(frame_tasks(job, [23, 24]), progress=False)
    assert [o.value["stage_opens"] for o in outs] == [1, 1]
    rc = cli.main(["render", str(shot[1]), "-o", str(tmp_path / "g.####.png"), "--frames", "23:24",
                   *TINY, "--camera", "/World/NoSuchCam"])
    err = capsys.readouterr().err
    assert rc == 3          # usdfire.exitcodes.FAILED: frames failed while rendering
    assert "2 of 2 frame(s) failed" in err and "frame 23: ValueError: /World/NoSuchCam" in err
    assert not list(tmp_path.glob("g.*"))


def test_tasks_after_a_failed_task_are_not_run():
    ran = []
    tasks = [Task("a", int, ("x",)), Task("b", ran.append, (1,), after="a"), Task("c", ran.append, (2,))]
    outs = run_tasks(tasks, progress=False)
    assert [o.ok for o in outs] == [False, False, True] and ran == [2]
    assert outs[1].error == "not run: a failed" and "ValueError" in outs[0].error


def test_contact_sheet_has_a_tile_per_wedge_and_text(tmp_path):
    a = tmp_path / "a.png"
    Image.fromarray(np.full((27, 48, 3), (200, 80, 20), np.uint8)).save(a)
    out = contact_sheet([(str(a), ["w00", "fire:spread:speed = 0.2"]),
                         (None, ["w01", "fire:spread:speed = 0.6"])], tmp_path / "s.png",
                         thumb_width=96)
    im = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert im.shape[1] == 2 * (96 + 4) + 4
    caption = im[4 + 54:, :100]
    assert (caption > 200).any()            # light caption text on the dark strip
    assert (np.abs(im[10:50, 10:90] - (200, 80, 20)).max(-1) < 10).mean() > 0.9


def test_workers_get_paths_and_numbers_not_stages(shot, tmp_path):
    import pickle

    from usdfire.render_job import RenderJob, frame_tasks, make_job
    from usdfire.farm.wedge import plan_wedges, wedge_tasks

    job = make_job(str(shot[1]), str(tmp_path / "f.####.png"), 1, (48, 27))
    t = frame_tasks(job, [24])[0]
    assert isinstance(t.args[0], RenderJob) and len(pickle.dumps(t.args)) < 1000
    sim, wedges = plan_wedges(shot[0], ["fire:spread:speed=0.2,0.6"], tmp_path / "w")
    for task in wedge_tasks(wedges, sim, None):
        assert all(isinstance(a, str) for a in task.args) and len(pickle.dumps(task.args)) < 1000


def test_farm_does_not_import_the_renderer():
    """``render`` depends on ``usdfire``, never the reverse: a farm node can
    simulate wedges without Mitsuba."""
    import subprocess
    import sys

    code = ("import sys, usdfire.farm.cluster, usdfire.farm.tasks, usdfire.farm.wedge, "
            "usdfire.farm.vary, usdfire.farm.frames, usdfire.farm.worker_cache, "
            "usdfire.contact_sheet; "
            "bad = [m for m in ('mitsuba', 'render') if m in sys.modules]; print(bad); sys.exit(bool(bad))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
