"""numpy arrays reach Dr.Jit through usdfire.backend.from_numpy only.

Dr.Jit's LLVM backend maps a contiguous numpy array without copying it and reads
such an input a whole 16-lane packet at a time, past the end of the buffer in the
last packet. The renderer's field bake segfaulted that way in about half of the
``python -m bench --only bench_render`` runs after a cold kernel cache. These
tests put an array's end right before a page that may not be read (a guard page)
and show that the direct construction crashes while ``from_numpy`` does not
(both in a child process), that ``from_numpy`` copies, pads and aligns, and that
no module of usdfire, the renderer, the benchmarks or the tests builds a Dr.Jit
array straight from numpy.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usdfire.backend import BACKEND, PAD_ELEMENTS, Float, Float64, TensorXf, UInt32, dr, from_numpy

ROOT = Path(__file__).resolve().parent.parent

_GUARDED = """
import ctypes, mmap, sys
import numpy as np
from usdfire.backend import Float, dr, from_numpy
page = mmap.PAGESIZE
buf = mmap.mmap(-1, 3 * page, prot=mmap.PROT_READ | mmap.PROT_WRITE)
base = ctypes.addressof(ctypes.c_char.from_buffer(buf))
libc = ctypes.CDLL(None)
libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
assert libc.mprotect(base + 2 * page, page, 0) == 0          # the page after the array
n = 1001                                                      # not a multiple of 4, 8 or 16 lanes
a = np.frombuffer(buf, dtype=np.float32, count=n, offset=2 * page - 4 * n)
a[:] = 1.0
x = from_numpy(Float, a) if sys.argv[1] == "from_numpy" else Float(a)
y = x * 2.0 + 1.0
dr.eval(y)
print("sum", float(dr.sum(y)[0]))
"""


def _guarded(how: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _GUARDED, how], cwd=str(ROOT), capture_output=True,
                          text=True, timeout=120)


@pytest.mark.skipif(BACKEND != "llvm" or not sys.platform.startswith("linux"),
                    reason="the over-read is the LLVM backend's; the guard page needs Linux mprotect")
def test_direct_construction_reads_past_the_array_and_from_numpy_does_not():
    direct = _guarded("direct")
    assert direct.returncode != 0, "Dr.Jit no longer reads past a mapped numpy array: from_numpy's reason is gone"
    safe = _guarded("from_numpy")
    assert safe.returncode == 0, safe.stderr[-2000:]
    assert "sum 3003.0" in safe.stdout


def test_from_numpy_copies_and_converts():
    a = np.arange(1000, dtype=np.float64)
    x = from_numpy(Float, a)
    a[:] = -1.0                                   # a mapped array would follow this change
    assert np.array_equal(np.asarray(x), np.arange(1000, dtype=np.float32))
    assert list(np.asarray(from_numpy(UInt32, [3, 1, 2]))) == [3, 1, 2]
    assert np.asarray(from_numpy(Float64, np.array([0.1, 0.2])))[0] == 0.1   # no float32 rounding
    t = from_numpy(TensorXf, np.arange(24, dtype=np.float32).reshape(2, 3, 4))
    assert t.shape == (2, 3, 4) and np.array_equal(np.asarray(t), np.arange(24).reshape(2, 3, 4))


def test_from_numpy_hands_dr_jit_an_aligned_buffer_with_zeros_after_it(monkeypatch):
    seen = []

    class Spy:                                    # stands in for a Dr.Jit type: keeps what it gets
        def __init__(self, v):
            seen.append(v)

    type_v, is_tensor_v = dr.type_v, dr.is_tensor_v
    monkeypatch.setattr(dr, "type_v", lambda t: dr.VarType.Float32 if t is Spy else type_v(t))
    monkeypatch.setattr(dr, "is_tensor_v", lambda t: False if t is Spy else is_tensor_v(t))
    from_numpy(Spy, np.arange(5) + 1)
    (v,) = seen
    assert v.shape == (5,) and v.dtype == np.float32 and v.ctypes.data % 64 == 0
    owner = v.base
    while owner.base is not None:
        owner = owner.base
    raw = np.asarray(owner).view(np.uint8)
    start = v.ctypes.data - raw.ctypes.data + v.nbytes
    tail = raw[start: start + 4 * PAD_ELEMENTS]
    assert tail.size == 4 * PAD_ELEMENTS and not tail.any()
    assert PAD_ELEMENTS >= 15                     # a 16-lane packet's over-read stays inside


# ------------------------------------------------------------------ the source scan
_TYPES = {"Float", "Float64", "Float32", "UInt", "UInt32", "UInt64", "Int", "Int32", "Int64", "Bool",
          "TensorXf", "TensorXi", "TensorXf64", "ArrayXf64"}
_NUMPY_CALLS = {"astype", "ravel", "reshape", "flatten", "copy", "transpose"}


def _numpy_argument(node: ast.AST) -> bool:
    """True for an argument that is plainly numpy: np.<f>(...), or x.astype/ravel/...(...)."""
    if isinstance(node, ast.Call):
        f = node.func
        if isinstance(f, ast.Attribute):
            if isinstance(f.value, ast.Name) and f.value.id in ("np", "numpy"):
                return True
            if f.attr in _NUMPY_CALLS:
                return True
    if isinstance(node, ast.BinOp):
        return _numpy_argument(node.left) or _numpy_argument(node.right)
    return False


def _direct_constructions(path: Path, root: Path = ROOT) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if not (isinstance(node, ast.Call) and node.args):
            continue
        f = node.func
        name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
        if name in _TYPES and _numpy_argument(node.args[0]):
            out.append(f"{path.relative_to(root)}:{node.lineno}: {ast.unparse(node)[:100]}")
    return out


def test_no_module_builds_a_dr_jit_array_straight_from_numpy():
    files = [p for d in ("usdfire", "render", "bench", "tests") for p in sorted((ROOT / d).rglob("*.py"))]
    found = [hit for p in files for hit in _direct_constructions(p)]
    assert not found, "use usdfire.backend.from_numpy:\n" + "\n".join(found)


def test_the_scan_finds_the_forms_it_looks_for(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("x = Float(a.astype(np.float32))\ny = mi.Float(np.log(b))\nz = UInt(c.ravel() * 2)\n"
                   "ok = Float(1.0)\nok2 = from_numpy(Float, a)\nok3 = Float(dr_array)\n")
    hits = [h.split(":")[1] for h in _direct_constructions(src, tmp_path)]
    assert hits == ["1", "2", "3"]
