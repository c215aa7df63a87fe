"""CLI habits: --version, every flag parsed with a clear message and exit 2,
distinct exit codes (usdfire.exitcodes), the frame-number rule in file names."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import usdfire

import numpy as np
import pytest

from usdfire.render_job import frame_path
from usdfire import exitcodes
from usdfire.cli import build_parser, main
from usdfire.frames import format_frame, frame_decimals, parse_frame_range

REPO = Path(__file__).resolve().parents[1]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "usdfire.cli", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=120)


def test_version():
    proc = _cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"usdfire {usdfire.__version__}"


@pytest.mark.parametrize("flag, value, message", [
    ("--frames", "a:b", "is not a frame range"),
    ("--frames", "1:", "is not a frame range"),
    ("--frames", "48:1", "before the start frame"),
    ("--resolution", "96x", "is not WxH"),
    ("--resolution", "96", "is not WxH"),
    ("--resolution", "0x10", "must be >= 1"),
    ("--spp", "many", "is not an integer"),
    ("--spp", "0", "must be >= 1"),
])
def test_bad_flags_exit_2_with_a_message_and_no_traceback(flag, value, message, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["render", "scene.usda", flag, value])
    assert exc.value.code == exitcodes.USAGE == 2
    err = capsys.readouterr().err
    assert message in err and f"argument {flag}" in err and "Traceback" not in err


@pytest.mark.parametrize("text, expected", [
    ("1:48", (1, 48, 1)), ("1-48", (1, 48, 1)), ("1001", (1001, 1001, 1)),
    ("1000.5:1001.5", (1000.5, 1001.5, 1)), (" 1 .. 4 ", (1, 4, 1)), ("-3:2", (-3, 2, 1)),
    ("30:48:6", (30, 48, 6)), ("1-48x6", (1, 48, 6)), ("1:2:0.5", (1, 2, 0.5)),
])
def test_frame_ranges_parsed(text, expected):
    assert parse_frame_range(text) == expected
    assert build_parser().parse_args(["render", "s.usda", f"--frames={text}"]).frames == expected


def test_exit_codes_are_distinct_and_documented(tmp_path, fire_stage, capsys):
    codes = [exitcodes.OK, exitcodes.STAGE_ERRORS, exitcodes.USAGE, exitcodes.FAILED,
             exitcodes.OUTPUT_BUSY, exitcodes.SCHEDULER, exitcodes.INTERRUPTED]
    assert len(set(codes)) == len(codes) and codes[:3] == [0, 1, 2]
    for c in codes:
        assert f"{c} " in exitcodes.__doc__
    # the input has errors: 1 (check, and render of a stage that is not there)
    bad = tmp_path / "bad.usda"
    bad.write_text('#usda 1.0\ndef FireSimulation "Fire" { double fire:spread:speed = -1 }\n')
    assert main(["check", str(bad)]) == exitcodes.STAGE_ERRORS
    assert main(["render", str(tmp_path / "missing.usda"), "-o", str(tmp_path / "f.png")]) \
        == exitcodes.STAGE_ERRORS
    assert "no such file" in capsys.readouterr().err
    # the command line is wrong: 2 (render's output extension, an unknown flag)
    assert main(["render", str(fire_stage), "-o", str(tmp_path / "f.jpg")]) == exitcodes.USAGE
    with pytest.raises(SystemExit) as exc:
        main(["simulate", str(fire_stage), "--no-such-flag"])
    assert exc.value.code == exitcodes.USAGE
    assert main(["check", str(fire_stage)]) == exitcodes.OK


def test_frame_number_rule():
    assert [format_frame(c) for c in (1, 12, 1001, 10000)] == ["0001", "0012", "1001", "10000"]
    assert format_frame(-3) == "-0003"
    codes = np.arange(1000.5, 1003.5)
    d = frame_decimals(codes)
    assert d == 1 and [format_frame(c, d) for c in codes] == ["1000.5", "1001.5", "1002.5"]
    assert frame_decimals([1, 2, 3]) == 0 and frame_decimals([1.25, 2.25]) == 2
    assert frame_decimals([1 / 3]) == 3                      # at most 3 decimals in names
    assert format_frame(100000.5, 1) == "100000.5"          # not %g's "100000"
    assert frame_path("out/f.####.png", 12) == "out/f.0012.png"
    assert frame_path("out/f.####.png", 1000.5) == "out/f.1000.5.png"
    assert frame_path("out/f.png", 7) == "out/f.0007.png"


def test_vdb_file_names_follow_the_rule(fire_stage, tmp_path):
    from usdfire.model import Grid
    from usdfire.stage.layers import OutputLayer
    from usdfire.stage.read import open_stage, stage_info
    from usdfire.stage.write import UsdSink

    out = OutputLayer(tmp_path / "fire.usd", fire_stage, stage_info(open_stage(fire_stage)))
    codes = [1000.5, 1001.5, 1002.5]
    sink = UsdSink(out, frame_codes=codes)
    for i, c in enumerate(codes):
        sink.volume("Smoke", c, {"density": Grid(data=np.full((2, 2, 2), i + 1.0, np.float32), voxel_size=1.0,
                                                 origin=np.zeros(3))})
    out.commit()
    (cache,) = tmp_path.glob("fire_vdb.*")
    assert sorted(p.name for p in cache.glob("*.vdb")) == [
        "World_Fire_Smoke.1000.5.vdb", "World_Fire_Smoke.1001.5.vdb", "World_Fire_Smoke.1002.5.vdb"]
