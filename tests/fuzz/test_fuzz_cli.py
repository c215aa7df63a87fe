"""Property-based fuzzing of ``check``, ``info`` and ``simulate`` over mutated valid stages.

For every example (one of three small scenes, one to three mutations from
:mod:`fuzz_mutations`), all three commands run in-process through
:func:`usdfire.cli.main`, and:

* nothing raises (no traceback);
* each exits 0, or 1 with an ``error:`` line naming a prim path ("/...") or
  the file at fault;
* ``check`` equals ``simulate``: when ``check`` passes, ``simulate`` succeeds or
  stops for a reason ``check`` cannot know (the memory estimate, a solver that
  diverged), and says so;
* a successful ``simulate`` writes a layer USD opens, whose every attribute
  value and every VDB voxel is finite (``ignitionTime``'s documented +inf aside);
* every input file keeps its bytes;
* each command finishes in bounded time and the process stays under 4 GB.

A bounded number of examples runs in the default suite; ``-m heavy`` runs
``USDFIRE_FUZZ_EXAMPLES`` (default 2000). Set ``USDFIRE_FUZZ_LOG=path.json`` to
collect the outcome classes of a run.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from pxr import Sdf, Usd, UsdVol

import bad_scenes
import fuzz_mutations as fm
from usdfire.cli import main

#: wall-clock bound per command (the scenes run in ~1 s; 2 shared cores)
COMMAND_SECONDS = 90.0
#: resident memory bound of the test process
MAX_RSS_BYTES = 4 * 2 ** 30
_OUTCOMES: Counter = Counter()
_CACHE: dict[str, Path] = {}


def _base(kind: str) -> Path:
    """Each valid scene built once per session, copied for every example."""
    if kind not in _CACHE:
        root = Path(tempfile.mkdtemp(prefix=f"usdfire_fuzz_{kind}_"))
        bad_scenes.SCENES[kind](root / kind)
        _CACHE[kind] = root / kind
    return _CACHE[kind]


def _run(argv) -> tuple[int, str, float]:
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:      # argparse
            rc = exc.code if isinstance(exc.code, int) else 2
        except BaseException:          # noqa: BLE001 - the property under test
            pytest.fail(f"{argv[0]} raised:\n{traceback.format_exc()}\n{out.getvalue()}{err.getvalue()}")
    return rc, out.getvalue() + err.getvalue(), time.perf_counter() - t0


_ERROR_LINE = re.compile(r"^error: (\S+)")


def _named(text: str, folder: Path) -> bool:
    """An ``error:`` line naming a prim path or a file."""
    for line in text.splitlines():
        m = _ERROR_LINE.match(line)
        if m and (m.group(1).startswith("/") or str(folder) in line):
            return True
    return False


def _classify(text: str) -> str:
    for line in text.splitlines():
        m = re.match(r"^error: (\S+?)(?:\.([\w:]+))?: (.*)", line)
        if m:
            words = re.sub(r"(?<![\w.])[-+]?(\d[\d.]*(e[-+]?\d+)?|nan|inf)|/\S+|'[^']*'|\(.*?\)", "#",
                           " ".join(m.group(3).split()[:4]))
            return f"{m.group(2) or 'prim'}: {words}"
    return "other"


def _finite(path: str, name: str, v) -> None:
    if v is None or isinstance(v, (str, bool, Sdf.AssetPath)):
        return
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        return
    never = name in ("primvars:fire:ignitionTime", "primvars:fire:ignitionTimeLattice")   # +inf = never (outputs.md)
    ok = np.isfinite(a) | (np.isposinf(a) if never else False)
    assert ok.all(), f"{path}.{name}: non-finite value written"


def _finite_layer(out: Path) -> None:
    """Every value the output layer itself holds (not the input it sublayers) is finite, and so
    is every voxel of the VDBs it names."""
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert layer is not None, f"{out} does not open"
    assert Usd.Stage.Open(str(out)) is not None
    specs = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: specs.append(p) if p.IsPropertyPath() else None)
    vdbs = set()
    for p in specs:
        spec = layer.GetAttributeAtPath(p)
        if spec is None:
            continue
        values = [spec.default] + [layer.QueryTimeSample(p, t) for t in layer.ListTimeSamplesForPath(p)]
        for v in values:
            if isinstance(v, Sdf.AssetPath) and v.path.endswith(".vdb"):
                vdbs.add(layer.ComputeAbsolutePath(v.path))
            _finite(str(p.GetPrimPath()), p.name, v)
    from usdfire.stage.vdb import read_vdb
    for path in sorted(vdbs)[:6]:
        for name, g in read_vdb(path).items():
            assert np.all(np.isfinite(g.data)), f"{path} {name}: non-finite voxels"


def fuzz_once(data) -> str:
    kind = data.draw(st.sampled_from(sorted(bad_scenes.SCENES)), label="scene")
    with tempfile.TemporaryDirectory(prefix="usdfire_fuzz_") as tmp:
        folder = Path(tmp) / kind
        shutil.copytree(_base(kind), folder)
        scene = folder / "scene.usda"
        stage = Usd.Stage.Open(str(scene))
        stage.SetEditTarget(stage.GetRootLayer())
        labels = []
        for name in data.draw(st.lists(st.sampled_from(sorted(fm.MUTATIONS)), min_size=1, max_size=3),
                              label="mutations"):
            try:
                labels.append(fm.MUTATIONS[name](data, folder, stage))
            except Exception as exc:  # noqa: BLE001 - USD refused to author it: not a stage we can make
                labels.append(f"{name} (not authorable: {type(exc).__name__})")
        stage.GetRootLayer().Save()
        del stage
        before = bad_scenes.digests(folder)
        out = Path(tmp) / "out" / "fire.usda"
        results = {}
        for cmd in ("check", "info", "simulate"):
            argv = [cmd, str(scene)] + (["-o", str(out), "-q"] if cmd == "simulate" else [])
            rc, text, secs = _run(argv)
            results[cmd] = (rc, text)
            assert secs < COMMAND_SECONDS, f"{cmd} took {secs:.0f} s ({labels})"
            assert rc in (0, 1), f"{cmd} exited {rc} ({labels}):\n{text}"
            if rc == 1:
                assert _named(text, folder), f"{cmd} failed without naming a prim or file ({labels}):\n{text}"
        assert bad_scenes.digests(folder) == before, f"an input file changed ({labels})"
        rc_check, rc_sim = results["check"][0], results["simulate"][0]
        sim_text = results["simulate"][1]
        if rc_check == 0 and rc_sim != 0:
            assert ("exceeds the" in sim_text or "non-finite value" in sim_text), \
                f"check passed but simulate failed ({labels}):\n{sim_text}"
        if rc_check == 1:
            assert rc_sim == 1, f"check refused but simulate ran ({labels})"
        if rc_sim == 0:
            _finite_layer(out)
        else:
            assert not out.exists()
        assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 < MAX_RSS_BYTES
        outcome = "simulated" if rc_sim == 0 else _classify(results["check"][1] + sim_text)
        _OUTCOMES[outcome] += 1
        event(outcome)
        return outcome


_SETTINGS = dict(deadline=None, derandomize=False, database=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                        HealthCheck.filter_too_much])


@settings(max_examples=25, **_SETTINGS)
@given(st.data())
def test_fuzz_default(data):
    fuzz_once(data)


@pytest.mark.heavy
@settings(max_examples=int(os.environ.get("USDFIRE_FUZZ_EXAMPLES", "2000")), **_SETTINGS)
@given(st.data())
def test_fuzz_heavy(data):
    fuzz_once(data)


def teardown_module(module):
    log = os.environ.get("USDFIRE_FUZZ_LOG")
    if log and _OUTCOMES:
        Path(log).write_text(json.dumps({"examples": sum(_OUTCOMES.values()),
                                         "classes": len(_OUTCOMES),
                                         "outcomes": dict(_OUTCOMES.most_common())}, indent=1))
    for path in _CACHE.values():
        shutil.rmtree(path.parent, ignore_errors=True)


@pytest.mark.parametrize("mutation", ["fps", "vdb", "type"])
def test_fuzzed_stage_in_a_real_process(tmp_path, mutation):
    """A few stages through ``python -m usdfire.cli`` as a user runs it: exit 1, no traceback."""
    folder = tmp_path / "s"
    shutil.copytree(_base("sphere"), folder)
    scene = folder / "scene.usda"
    stage = Usd.Stage.Open(str(scene))
    stage.SetEditTarget(stage.GetRootLayer())
    if mutation == "fps":
        stage.SetTimeCodesPerSecond(0.0)
    elif mutation == "vdb":
        (folder / "wind.vdb").write_bytes((folder / "wind.vdb").read_bytes()[:200])
    else:
        spec = stage.GetRootLayer().GetPrimAtPath("/World/Ball")
        spec.RemoveProperty(spec.properties["fire:fuel:density"])
        Sdf.AttributeSpec(spec, "fire:fuel:density", Sdf.ValueTypeNames.String).default = "dense"
    stage.GetRootLayer().Save()
    before = bad_scenes.digests(folder)
    for cmd in ("check", "simulate") if mutation != "type" else ("check", "info", "simulate"):
        argv = [sys.executable, "-m", "usdfire.cli", cmd, str(scene)]
        argv += ["-o", str(tmp_path / "out" / "fire.usda"), "-q"] if cmd == "simulate" else []
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 1, proc.stdout + proc.stderr
        assert "Traceback" not in proc.stderr
        assert _named(proc.stdout + proc.stderr, folder), proc.stdout + proc.stderr
    assert bad_scenes.digests(folder) == before
    assert not (tmp_path / "out" / "fire.usda").exists()
