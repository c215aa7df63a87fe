"""Same input and seed -> byte-identical output layer and VDBs, on any number of threads.

Each test simulates one stage twice to the same output path (the first result
moved aside), the second time on another Dr.Jit thread count, and compares every
file byte for byte. ``SOURCE_DATE_EPOCH`` fixes the date in the layer's
provenance comment (and leaves wall-clock timings out of it).
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import bad_scenes
from usdfire.backend import dr
from usdfire.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _twice(stage: Path, out_dir: Path, monkeypatch) -> tuple[dict, dict]:
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    out = out_dir / "run" / "fire.usda"
    threads = dr.thread_count()
    runs = []
    try:
        for n in (threads, 1 if threads != 1 else 2):
            dr.set_thread_count(n)
            assert main(["simulate", str(stage), "-o", str(out), "-q"]) == 0
            runs.append(_files(out.parent))
            shutil.rmtree(out.parent)
    finally:
        dr.set_thread_count(threads)
    return runs[0], runs[1]


def _assert_identical(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    differ = [name for name in a if a[name] != b[name]]
    assert not differ, f"{len(differ)} of {len(a)} files differ: {differ[:5]}"


def test_small_fluid_scene_byte_identical(tmp_path, monkeypatch):
    """Default-suite variant: fronts, flames and a 16³ stable-fluids grid over 4 frames."""
    stage_path = bad_scenes.plane_scene(tmp_path / "plane")
    from pxr import Gf, Usd
    stage = Usd.Stage.Open(str(stage_path))
    stage.SetEditTarget(stage.GetRootLayer())
    sim = stage.GetPrimAtPath("/World/Fire")
    sim.GetAttribute("fire:fluid:enabled").Set(True)
    sim.GetAttribute("fire:fluid:resolution").Set(Gf.Vec3i(16, 16, 16))
    sim.GetAttribute("fire:flames:density").Set(400.0)
    stage.GetRootLayer().Save()
    a, b = _twice(stage_path, tmp_path, monkeypatch)
    # VDBs are compared too (a grid equal to its previous frame is not written again)
    assert sum(name.endswith(".vdb") for name in a) >= 1
    _assert_identical(a, b)


def test_voxel_scene_byte_identical(tmp_path, monkeypatch):
    a, b = _twice(bad_scenes.volume_scene(tmp_path / "volume"), tmp_path, monkeypatch)
    assert any(name.endswith(".vdb") for name in a)
    _assert_identical(a, b)


@pytest.mark.heavy
def test_smoke_example_byte_identical(tmp_path, monkeypatch):
    """``examples/smoke/scene.usda`` (72 frames, 40×56×40 fluid) twice: every file identical."""
    a, b = _twice(ROOT / "examples" / "smoke" / "scene.usda", tmp_path, monkeypatch)
    assert sum(name.endswith(".vdb") for name in a) >= 1     # grids equal to the previous frame are not rewritten
    _assert_identical(a, b)
