"""A per-process cache of opened files (stages), so a worker opens a stage once
and renders many frames from it.

The key is the file's identity on disk: resolved path, size and modification
time (ns). A layer rewritten in place (a wedge simulated again) is therefore
opened afresh; an unchanged one is served from memory. At most ``capacity``
entries are kept (least recently used goes first), so a long-lived farm worker
that sees many shots does not grow without bound.
"""
from __future__ import annotations

import os
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable

_LOCK = threading.Lock()
_CACHE: "OrderedDict[tuple, Any]" = OrderedDict()
#: how many times this process opened each resolved path (for tests and logs)
OPENS: dict[str, int] = {}


def file_key(path: str | os.PathLike) -> tuple[str, int, int]:
    """(resolved path, size in bytes, mtime in ns); ``FileNotFoundError`` if missing."""
    p = Path(path).resolve()
    st = p.stat()
    return str(p), st.st_size, st.st_mtime_ns


def cached_open(path: str | os.PathLike, opener: Callable[[str], Any], capacity: int = 4) -> Any:
    """``opener(resolved_path)`` the first time this process sees this version of
    the file, the cached object afterwards."""
    key = file_key(path)
    with _LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    obj = opener(key[0])
    with _LOCK:
        OPENS[key[0]] = OPENS.get(key[0], 0) + 1
        _CACHE[key] = obj
        _CACHE.move_to_end(key)
        while len(_CACHE) > max(1, capacity):
            _CACHE.popitem(last=False)
    return obj


def opens(path: str | os.PathLike) -> int:
    """How many times this process has opened ``path`` through :func:`cached_open`."""
    return OPENS.get(str(Path(path).resolve()), 0)


def clear() -> None:
    with _LOCK:
        _CACHE.clear()
        OPENS.clear()
