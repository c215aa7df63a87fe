"""Which frames still need rendering, and atomic image writes.

Resume: a frame is done when its final file exists. Frames are only ever
written to a temporary name in the same folder and renamed into place
(``os.replace``, atomic on POSIX file systems, NFS included for a rename within
one directory), so an existing final file is a complete one; a job killed
mid-write leaves at most a hidden temporary (``.frame.0012.tmp<pid>-<id>.png``),
which is not taken for a frame and is removed by the next run of that frame.
"""
from __future__ import annotations

import os
import uuid
from contextlib import contextmanager
from pathlib import Path


def temp_name(final: str | os.PathLike) -> Path:
    """A hidden, unique temporary next to ``final`` with the same extension (the
    image writer picks the format by extension)."""
    p = Path(final)
    return p.with_name(f".{p.stem}.tmp{os.getpid()}-{uuid.uuid4().hex[:6]}{p.suffix}")


def stale_temps(final: str | os.PathLike) -> list[Path]:
    """Temporaries that earlier, killed writes of ``final`` left behind."""
    p = Path(final)
    if not p.parent.is_dir():
        return []
    return sorted(p.parent.glob(f".{p.stem}.tmp*{p.suffix}"))


@contextmanager
def atomic_file(final: str | os.PathLike):
    """Yield a temporary path to write; on leaving the block without an error it
    is renamed to ``final``, on an error it is removed."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_name(final)
    try:
        yield tmp
        if not tmp.exists():
            raise OSError(f"{tmp}: the writer produced no file")
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()


def frames_to_render(paths: dict[int, str], overwrite: bool = False) -> list[int]:
    """Frames (keys of ``paths``: frame -> final image path) to render: all with
    ``overwrite``, else those whose file is missing."""
    if overwrite:
        return sorted(paths)
    return sorted(f for f, p in paths.items() if not Path(p).is_file())
