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

