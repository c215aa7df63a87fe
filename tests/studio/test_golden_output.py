"""Golden output: ``check`` and ``info`` on the composed studio asset, byte for byte.

The fire setup of :mod:`studio.fire_setup` over ``tests/assets/studio`` is run
through the installed ``usdfire`` command in fresh processes with different
``PYTHONHASHSEED`` s (so no set or dict order can leak into what is printed):
stdout must be byte-identical between the runs and equal the committed text in
``tests/studio/golden/`` once the two machine-dependent parts are replaced by
placeholders — the folders (``<asset>``, ``<tmp>``) and the free memory the
preflight line quotes (``<available>``: the machine's state, not the stage's,
so it is the one part of ``info`` that may differ between two runs). stderr must hold no raw USD line
(``Warning: in ...``, ``Error: in ...``): USD's own diagnostics arrive as one
summary line per kind, and ``--verbose`` lists each.

Regenerate after an intended change of wording with
``UPDATE_GOLDEN=1 .venv/bin/python -m pytest tests/studio/test_golden_output.py``.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from studio.fire_setup import ASSET_DIR, make_fire_layer

GOLDEN = Path(__file__).parent / "golden"
RAW_USD = re.compile(r"^(Warning|Error|Coding Error|Runtime Error)( \(secondary thread\))?: in ", re.M)


def _usdfire(*argv, seed: int) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONHASHSEED=str(seed))
    code = "import sys; from usdfire.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *map(str, argv)], capture_output=True, text=True,
                          env=env, timeout=300)


def _available(text: str) -> str:
    return re.sub(r"\([0-9.]+ [KMGT]?i?B available", "(<available>", text)


def _normal(text: str, tmp: Path) -> str:
    return _available(text.replace(str(ASSET_DIR), "<asset>").replace(str(tmp), "<tmp>"))


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("golden")
    return make_fire_layer(tmp / "scene.usda", frames=16), tmp


@pytest.mark.parametrize("command", ["check", "info"])
def test_studio_output_is_byte_identical_and_golden(scene, command):
    path, tmp = scene
    runs = [_usdfire(command, path, seed=seed) for seed in (1, 2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
        assert not RAW_USD.search(r.stderr), r.stderr        # no raw USD lines without --verbose
        assert "USD: 1 file(s) of a format this USD build cannot read (<asset>/components/board/" \
               "board.mtlx)" in _normal(r.stdout + r.stderr, tmp)
    # byte-identical, but for the free memory of the machine (not of the stage) in info's preflight
    same = [_available(r.stdout) for r in runs]
    assert same[0] == same[1] and runs[0].stderr == runs[1].stderr
    got = _normal(runs[0].stdout, tmp)
    golden = GOLDEN / f"{command}.txt"
    if os.environ.get("UPDATE_GOLDEN"):
        golden.write_text(got)
    assert got == golden.read_text()


def test_verbose_lists_every_usd_diagnostic(scene):
    path, tmp = scene
    r = _usdfire("info", path, "--verbose", seed=3)
    assert r.returncode == 0
    err = _normal(r.stderr, tmp)
    assert ("USD warning in _ReportErrors: In </Set/Board/Looks/Board>: Could not open asset "
            "@<asset>/components/board/board.mtlx@ for reference") in err
    assert "0x" not in err                    # pointer addresses removed: the same text every run
