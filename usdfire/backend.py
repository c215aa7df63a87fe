"""The one place that decides the Dr.Jit backend.

Every solver kernel imports its array types from here::

    from usdfire.backend import dr, Float, UInt, Int, Array3f, TensorXf, Texture3f, Loop

The choice, made once per process:

* ``USDFIRE_BACKEND=cuda`` or ``llvm`` forces a backend;
* otherwise CUDA is used when Dr.Jit reports a usable device, else LLVM (CPU).

Dr.Jit's LLVM backend needs libLLVM >= 17 (Mitsuba's kernels abort with
"Cannot select fminimum" on the LLVM 14/15 that Debian ships by default), so
the path of Debian's ``libllvm19`` is exported as ``DRJIT_LIBLLVM_PATH`` before
Dr.Jit is imported, unless the user set that variable already.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as _np

_LLVM_CANDIDATES = (
    "/usr/lib/x86_64-linux-gnu/libLLVM-19.so",
    "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1",
    "/usr/lib/llvm-19/lib/libLLVM.so",
    "/usr/lib/aarch64-linux-gnu/libLLVM-19.so",
)

if "DRJIT_LIBLLVM_PATH" not in os.environ:
    for _cand in _LLVM_CANDIDATES:
        if Path(_cand).exists():
            os.environ["DRJIT_LIBLLVM_PATH"] = _cand
            break

import drjit as dr  # noqa: E402


def _pick() -> str:
    forced = os.environ.get("USDFIRE_BACKEND", "").strip().lower()
    if forced in ("cuda", "llvm"):
        return forced
    if forced:
        raise RuntimeError(f"USDFIRE_BACKEND={forced!r}: expected 'cuda' or 'llvm'")
    try:
        if dr.has_backend(dr.JitBackend.CUDA):
            return "cuda"
    except Exception:  # pragma: no cover - depends on the machine
        pass
    return "llvm"


BACKEND: str = _pick()

if BACKEND == "cuda":  # pragma: no cover - no GPU in CI
    import drjit.cuda as _mod
    import drjit.cuda.ad as _admod
else:
    import drjit.llvm as _mod
    import drjit.llvm.ad as _admod

Float = _mod.Float
Float64 = _mod.Float64
ArrayXf64 = _mod.ArrayXf64
ArrayXi = _mod.ArrayXi
Int = _mod.Int
UInt = _mod.UInt
UInt32 = _mod.UInt32
UInt64 = _mod.UInt64
Bool = _mod.Bool
Array3f = _mod.Array3f
Array3i = _mod.Array3i
Array3u = _mod.Array3u
TensorXf = _mod.TensorXf
TensorXi = _mod.TensorXi
Texture3f = _mod.Texture3f
PCG32 = _mod.PCG32
ad = _admod

#: Mitsuba variant matching this backend (used only by ``render/``).
MITSUBA_VARIANT: str = "cuda_ad_rgb" if BACKEND == "cuda" else "llvm_ad_rgb"



# ------------------------------------------------------------------ from numpy
#: elements of zeros after every array :func:`from_numpy` hands to Dr.Jit: at least the
#: widest packet of the LLVM backend (16 lanes with AVX-512) minus one
PAD_ELEMENTS = 64
_ALIGN = 64          #: bytes; Dr.Jit's own allocations are aligned alike
_NUMPY_OF = {
    dr.VarType.Bool: _np.bool_, dr.VarType.Float16: _np.float16, dr.VarType.Float32: _np.float32,
    dr.VarType.Float64: _np.float64, dr.VarType.Int8: _np.int8, dr.VarType.UInt8: _np.uint8,
    dr.VarType.Int32: _np.int32, dr.VarType.UInt32: _np.uint32, dr.VarType.Int64: _np.int64,
    dr.VarType.UInt64: _np.uint64,
}


def from_numpy(dtype, a):
    """``dtype(a)`` for numpy data ``a``: a flat Dr.Jit array type (``Float``,
    ``UInt32``, ``mi.Float``, ...) or a tensor type (``TensorXf``, ``mi.TensorXf``:
    ``a``'s shape is kept), over a private copy of ``a`` converted to the type's
    element type. Every numpy array that usdfire, its renderer, the benchmarks and
    the tests hand to Dr.Jit goes through here (``tests/test_from_numpy.py`` scans
    the sources for a Dr.Jit constructor applied to numpy data).

    Dr.Jit's LLVM backend maps a contiguous numpy array without copying it, and its
    kernels read such an input a whole packet (16 lanes) at a time, the last packet
    too: past the end of the numpy buffer. That segfaults where the buffer ends less
    than a packet before an unmapped page (seen in the renderer's field bake of
    11.4 M voxels, in about half of the runs after a cold kernel cache), and a mapped
    array follows any later change of its numpy array until the kernel that reads it
    runs. The copy made here is padded with :data:`PAD_ELEMENTS` zeros and aligned to
    64 bytes, like Dr.Jit's own allocations (the LLVM backend specialises a kernel on
    the alignment of its inputs, so numpy's alignment would compile kernels again).
    """
    npt = _np.dtype(_NUMPY_OF[dr.type_v(dtype)])
    src = _np.asarray(a, dtype=npt)
    n = src.size
    raw = _np.empty((n + PAD_ELEMENTS) * npt.itemsize + _ALIGN, _np.uint8)
    skip = (-raw.ctypes.data) % _ALIGN
    flat = raw[skip: skip + (n + PAD_ELEMENTS) * npt.itemsize].view(npt)
    flat[n:] = 0
    view = flat[:n]
    view[:] = src.ravel()
    if dr.is_tensor_v(dtype):
        return dtype(view.reshape(src.shape))
    return dtype(view)
