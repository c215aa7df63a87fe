"""A file that is not a USD layer, given to any command, is one clean error: the file
named, exit 1 (STAGE_ERRORS), no traceback; both readers open a stage through
``usdfire.stage.query.open_stage`` and its one error contract (``StageError``)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from usdfire import exitcodes
from usdfire.cli import main
from usdfire.stage.problems import StageError
from usdfire.stage.query import open_stage

REPO = Path(__file__).resolve().parents[1]

#: a .usda whose text is not usda, and one of bytes that are not text at all
JUNK = {"text.usda": b"this is not a usd layer\n{ ]\n", "bytes.usda": bytes(range(256)) * 4,
        "empty.usdc": b""}


@pytest.fixture(params=sorted(JUNK))
def junk(request, tmp_path) -> Path:
    path = tmp_path / request.param
    path.write_bytes(JUNK[request.param])
    return path


def test_open_stage_raises_stage_error_naming_the_file(junk):
    with pytest.raises(StageError) as exc:
        open_stage(junk)
    assert exc.value.problems[0].path == str(junk)


@pytest.mark.parametrize("command", [["render", "-o", "{out}/frame.png"], ["check"], ["info"],
                                     ["simulate", "-o", "{out}/fire.usda"]])
def test_a_junk_layer_is_a_clean_error_for_every_command(junk, tmp_path, capsys, command):
    """In process: an exception escaping ``main`` would fail the test (it is the traceback)."""
    out = tmp_path / "out"
    out.mkdir()
    code = main([command[0], str(junk)] + [a.format(out=out) for a in command[1:]])
    text = capsys.readouterr()
    assert code == exitcodes.STAGE_ERRORS, text
    assert str(junk) in text.err + text.out
    assert list(out.iterdir()) == []                 # nothing written


def test_render_of_a_junk_layer_prints_no_traceback(tmp_path):
    junk = tmp_path / "junk.usda"
    junk.write_bytes(JUNK["bytes.usda"])
    proc = subprocess.run([sys.executable, "-m", "usdfire.cli", "render", str(junk), "-o",
                           str(tmp_path / "frame.png")], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == exitcodes.STAGE_ERRORS, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert proc.stderr.startswith(f"usdfire render: error: {junk}: cannot open stage"), proc.stderr
    assert not (tmp_path / "frame.png").exists()
