"""The guarded file reader, reproducible VDB bytes and the finite-output sink, unit by unit."""
from __future__ import annotations

import numpy as np
import pyopenvdb
import pytest

import bad_scenes
from usdfire.finite import FiniteSink, NonFiniteOutput
from usdfire.model import Grid, MemorySink
from usdfire.stage import files, vdb
from usdfire.stage.problems import StageError
from usdfire.stage.reproducible import stable_vdb_uuid


def test_every_truncation_of_a_vdb_is_named_by_the_layout_walk(tmp_path):
    bad_scenes.write_wind_vdb(tmp_path / "w.vdb")
    data = (tmp_path / "w.vdb").read_bytes()
    assert files.vdb_layout_problem(data) is None
    for n in range(0, len(data), 7):
        assert files.vdb_layout_problem(data[:n]) is not None, n


def test_guarded_reader_names_prim_attribute_and_path(tmp_path):
    for content, text in ((None, "does not exist"), (b"", "is empty"), (b"hello world", "not in that format")):
        p = tmp_path / "f.vdb"
        if content is not None:
            p.write_bytes(content)
        with pytest.raises(StageError) as exc:
            files.read_vdb_grid(p, "/World/Log/density", "filePath", "density")
        (problem,) = exc.value.problems
        assert (problem.path, problem.attribute) == ("/World/Log/density", "filePath")
        assert text in problem.message and str(p) in problem.message
        p.unlink(missing_ok=True)


def test_sparse_grid_sized_from_metadata_without_reading_voxels(tmp_path):
    g = pyopenvdb.FloatGrid()
    acc = g.getAccessor()
    acc.setValueOn((0, 0, 0), 1.0)
    acc.setValueOn((3000, 3000, 3000), 1.0)
    g.name = "density"
    pyopenvdb.write(str(tmp_path / "s.vdb"), grids=[g])
    info = vdb.read_grid_info(tmp_path / "s.vdb")["density"]
    assert info.active_voxels == 2 and info.dense_voxels == 3001 ** 3
    problems = files.vdb_problems(tmp_path / "s.vdb", "/V", "filePath", "density", False, "fieldName")
    assert len(problems) == 1 and "2 active voxels" in problems[0].message


def test_same_grids_same_bytes_and_still_readable(tmp_path):
    grid = Grid(data=np.arange(27, dtype=np.float32).reshape(3, 3, 3), voxel_size=0.5, origin=np.zeros(3))
    a = vdb.write_vdb(tmp_path / "a.vdb", {"density": grid})
    b = vdb.write_vdb(tmp_path / "b.vdb", {"density": grid})
    assert a.read_bytes() == b.read_bytes()
    back = vdb.read_vdb(a)["density"]
    assert np.array_equal(back.data, grid.data)
    other = vdb.write_vdb(tmp_path / "c.vdb", {"density": Grid(data=grid.data + 1, voxel_size=0.5, origin=np.zeros(3))})
    assert other.read_bytes()[21:57] != a.read_bytes()[21:57]   # another content, another UUID
    with pytest.raises(ValueError):
        (tmp_path / "x.vdb").write_bytes(b"not a vdb at all, not at all, not at all, no")
        stable_vdb_uuid(tmp_path / "x.vdb")


def test_finite_sink_stops_on_nan_names_solver_and_frame():
    mem = MemorySink()
    sink = FiniteSink(mem, "voxel fire")
    sink.vertex_primvar("/World/Plane", "fire:ignitionTime", np.array([1.0, np.inf]))  # documented sentinel
    with pytest.raises(NonFiniteOutput, match="solver 'voxel fire'.*Burn/Log.*at frame 7"):
        sink.volume("Burn/Log", 7.0, {"density": Grid(data=np.array([[[np.nan]]], np.float32), voxel_size=1.0,
                                                      origin=np.zeros(3))})
    with pytest.raises(NonFiniteOutput, match="-inf"):
        sink.vertex_primvar("/World/Plane", "fire:ignitionTime", np.array([-np.inf]))
    with pytest.raises(NonFiniteOutput):
        sink.points("Particles", 2.0, np.zeros((2, 3)), widths=np.array([1.0, np.inf]))
    assert ("volume", "Burn/Log") not in mem.records
