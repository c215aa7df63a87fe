"""The output layer and its cache folder, committed together as one unit.

Layout next to the output (``fire.usd`` here)::

    fire.usd                       the layer (subLayers = [@./input.usda@])
    fire_vdb.20261215T044012-4711-a3f0/  Smoke.0001.vdb, Burn_Table.0001.vdb, ...
    .fire.usd.lock                 while a run writes: its lock (see below)

**One folder per run.** A run writes its ``.vdb`` files straight into a new
folder ``<stem>_vdb.<run id>/`` (the run id is the start time, the process
id and 4 random hex digits), which no existing layer names. The commit is then:

1. export the layer to a hidden temporary ``.<name>.<run id>.tmp<ext>`` beside
   the output (its asset paths already name the new folder);
2. ``os.replace`` it onto the output: the one atomic switch from the previous
   output (old layer + old folder) to the new one (new layer + new folder);
3. remove the previous run's folder and any temporaries of killed runs.

A process killed (SIGKILL) before step 2 leaves the previous output whole and a
stray run folder that no layer names; killed after it, the new output is whole
and the old folder is stray. Stray folders are never read (no layer names them)
and are removed by the next run that commits. Only folders this module made
for the same output are removed: they hold a ``.usdfire-run`` marker naming
the output file, and a folder holding any file the run read as input
(``keep``) is left alone.

**One run per output.** The run holds an exclusive ``flock`` on
``.<name>.lock`` from start to commit; a second run onto the same output is
refused at once with :class:`OutputBusy` (the lock file names the holder's
process id). The kernel drops the lock when its process dies, so a killed run
never blocks the next one; the lock file is removed when the run ends (a
killed run's is reused by the next).

**Permissions.** Folders are made with ``mkdir`` and files with the default
mode, so both follow the user's umask like any file the user writes; the layer
is given ``0o666 & ~umask`` explicitly.

**Format.** The extension picks it: ``.usda`` is text, ``.usdc`` and ``.usd``
are binary crate files (compact and fast for per-frame samples; ``.usd`` is
written as crate).

**Anchoring.** While the run composes, the in-memory layer sublayers the input
by its absolute path. The relative path (``./input.usda``, relative to the
output's folder) is set only on the copy that is exported, which no stage has
open, so USD never tries to resolve a relative path against an anonymous layer.

Test-only hook: ``USDFIRE_TEST_PAUSE_AT=<step>`` with ``USDFIRE_TEST_PAUSE_FILE=<path>``
makes the run create ``<path>`` when it reaches ``<step>`` and wait until the
file is removed (at most 120 s), so a test can kill the process at that point.
Steps: ``started`` (lock held, nothing written), ``vdbs-written``,
``layer-written`` (temporary layer exported), ``layer-replaced`` (the switch
done, old folder still there), ``cleaned``.

The input layer is only ever opened for reading.
"""
from __future__ import annotations

import errno
import fcntl
import os
import secrets
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Iterable

from pxr import Sdf, Usd, UsdGeom

import usdfire
from usdfire.model import StageInfo
from usdfire.stage.reproducible import source_date_epoch

#: file inside every per-run cache folder: marks it as ours (safe to remove)
RUN_MARKER = ".usdfire-run"
#: steps of a run where the test-only pause hook can stop it
PAUSE_STEPS = ("started", "vdbs-written", "layer-written", "layer-replaced", "cleaned")


class OutputBusy(RuntimeError):
    """Another ``usdfire simulate`` holds the output's lock."""


def current_umask() -> int:
    """The process umask, read without changing it (Linux ``/proc``; else set and restore)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _pause(step: str) -> None:
    """Test-only: stop at ``step`` while ``USDFIRE_TEST_PAUSE_FILE`` exists (see module doc)."""
    if os.environ.get("USDFIRE_TEST_PAUSE_AT") != step:
        return
    flag = os.environ.get("USDFIRE_TEST_PAUSE_FILE")
    if not flag:
        return
    Path(flag).write_text(f"{os.getpid()} {step}\n")
    deadline = time.monotonic() + 120.0
    while Path(flag).exists() and time.monotonic() < deadline:
        time.sleep(0.02)


class _RunLock:
    """An exclusive, non-blocking ``flock`` on ``.<output name>.lock``, removed on release.

    After the lock is taken the path is checked to still name the locked file
    (a releasing run unlinks it while holding the lock), else it is retried.
    """

    def __init__(self, output: Path):
        self.path = output.with_name(f".{output.name}.lock")
        self.fd = -1
        for _ in range(50):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = ""
                try:
                    holder = os.pread(fd, 200, 0).decode(errors="replace").strip()
                except OSError:
                    pass
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EACCES, errno.EAGAIN):
                    raise OutputBusy(f"{output}: another usdfire run is writing this output "
                                     f"({holder or 'holder unknown'}; lock {self.path}); wait for "
                                     f"it to finish or choose another -o") from None
                raise
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                break
            os.close(fd)       # the holder removed it as we opened it: take the new one
        else:
            raise OutputBusy(f"{output}: could not take the lock {self.path}")
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"pid {os.getpid()} since {time.strftime('%Y-%m-%dT%H:%M:%S%z')}".encode(), 0)

    def release(self) -> None:
        if self.fd >= 0:
            try:
                os.unlink(self.path)     # while still holding the lock (see the class doc)
            except OSError:
                pass
            os.close(self.fd)            # closing drops the flock
            self.fd = -1


def _layer_format_args(path: Path) -> dict:
    return {"format": "usdc"} if path.suffix == ".usd" else {}


def _new_run_id(output: Path) -> str:
    """The name part of a run's cache folder ``<stem>_vdb.<run id>``: a time stamp, the
    pid and a random tag; with ``SOURCE_DATE_EPOCH`` (the reproducible-builds
    convention) that date and the first counter whose folder does not exist yet, so
    the same run into a fresh folder writes byte-identical layers."""
    epoch = source_date_epoch()
    if epoch is not None:
        stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime(epoch))
        n = 1
        while (output.parent / f"{output.stem}_vdb.{stamp}-{n}").exists():
            n += 1
        return f"{stamp}-{n}"
    return f"{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}-{secrets.token_hex(2)}"


class OutputLayer:
    """An in-memory stage whose root layer becomes ``output``; commit() writes it.

    Use as a context manager: leaving the block with an exception discards
    everything written by this run (no half-written output on disk) and
    releases the lock. ``keep``: files the run reads (fuel and wind VDBs); a
    stale cache folder holding one of them is never removed.
    """

    def __init__(self, output: str | Path, input_path: str | Path, info: StageInfo,
                 provenance: dict | None = None, keep: Iterable[str | Path] = ()):
        self.output = Path(output).resolve()
        self.input_path = Path(input_path).resolve()
        if self.output == self.input_path:
            raise ValueError(f"output {self.output} would overwrite the input layer")
        self.info = info
        self.provenance = dict(provenance or {})
        self.keep = {Path(p).resolve() for p in keep if p}
        self.output.parent.mkdir(parents=True, exist_ok=True)
        self._lock = _RunLock(self.output)
        self.run_id = _new_run_id(self.output)      # under the lock: no other run picks the same
        self.vdb_dir_name = f"{self.output.stem}_vdb.{self.run_id}"
        self.run_dir = self.output.parent / self.vdb_dir_name
        self._run_dir_made = False
        self.layer = Sdf.Layer.CreateAnonymous(".usda")
        self.layer.subLayerPaths.append(str(self.input_path))
        self.stage = Usd.Stage.Open(self.layer)
        self.stage.SetEditTarget(self.layer)
        self._copy_metadata()
        self._committed = False
        _pause("started")

    # -- metadata -----------------------------------------------------------
    def _copy_metadata(self) -> None:
        info, st = self.info, self.stage
        if info.default_prim:
            st.GetRootLayer().defaultPrim = info.default_prim
        UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y if info.up_axis == "Y" else UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(st, info.meters_per_unit)
        st.SetTimeCodesPerSecond(info.time_codes_per_second)
        src = Sdf.Layer.FindOrOpen(str(self.input_path))
        if src is not None and src.HasFramesPerSecond():   # preserved as authored, never invented
            st.SetFramesPerSecond(src.framesPerSecond)
        st.SetStartTimeCode(info.start_time_code)
        st.SetEndTimeCode(info.end_time_code)

    def set_time_range(self, start: float, end: float) -> None:
        self.stage.SetStartTimeCode(start)
        self.stage.SetEndTimeCode(end)

    def _comment(self) -> str:
        # SOURCE_DATE_EPOCH (reproducible-builds convention): a fixed date, so reruns are byte-identical
        epoch = source_date_epoch()
        when = time.gmtime(epoch) if epoch is not None else time.localtime()
        lines = [f"Written by usdfire {usdfire.__version__} on "
                 f"{time.strftime('%Y-%m-%dT%H:%M:%S%z', when)}.",
                 f"Command: {shlex.join(sys.argv)}",
                 f"Input: {os.path.relpath(self.input_path, self.output.parent)}"]
        lines += [f"{k}: {v}" for k, v in self.provenance.items()]
        return "\n".join(lines)

    # -- files --------------------------------------------------------------
    def vdb_path(self, file_name: str) -> tuple[Path, str]:
        """(path to write now, asset path relative to the final layer).

        The run's own folder is made on first use (``mkdir``: the umask applies).
        """
        if not self._run_dir_made:
            self.run_dir.mkdir()
            (self.run_dir / RUN_MARKER).write_text(f"usdfire {usdfire.__version__} run {self.run_id} "
                                                  f"for {self.output.name}\n")
            self._run_dir_made = True
        return self.run_dir / file_name, f"./{self.vdb_dir_name}/{file_name}"

    def _export_copy(self) -> Sdf.Layer:
        """The layer as it is written: relative sublayer path, provenance (see module doc)."""
        out = Sdf.Layer.CreateAnonymous(self.output.suffix or ".usda")
        out.TransferContent(self.layer)
        rel_input = os.path.relpath(self.input_path, self.output.parent)
        out.subLayerPaths[0] = rel_input if rel_input.startswith(".") else f"./{rel_input}"
        out.comment = self._comment()
        out.documentation = "usdfire simulation output (only the simulation's opinions)"
        if self._run_dir_made:
            data = dict(out.customLayerData)
            data["usdfire:cacheFolder"] = self.vdb_dir_name
            out.customLayerData = data
        return out

    def _stale(self) -> list[Path]:
        """Earlier runs' cache folders and temporaries next to the output (never this run's)."""
        parent, stem, name = self.output.parent, self.output.stem, self.output.name
        out = []
        for p in parent.glob(f"{stem}_vdb.*"):
            if p.is_dir() and p != self.run_dir and self._ours(p):
                out.append(p)
        legacy = parent / f"{stem}_vdb"           # usdfire <= 0.1 wrote one shared folder
        other_layers = [p for p in parent.glob(f"{stem}.usd*") if p != self.output]
        if legacy.is_dir() and not other_layers and all(f.suffix == ".vdb" and f.is_file()
                                                        for f in legacy.iterdir()):
            out.append(legacy)
        out += [p for p in parent.glob(f".{stem}_vdb.*") if p.is_dir()]    # <= 0.1 temporaries
        out += [p for p in parent.glob(f".{name}.*.tmp*") if p.is_file()
                and not p.name.startswith(f".{name}.{self.run_id}.")]
        out += [p for p in parent.glob(f".{stem}.tmp*{self.output.suffix}") if p.is_file()]
        return [p for p in out if not self._holds_kept(p)]

    def _ours(self, folder: Path) -> bool:
        """A run folder of this output (its marker names the output: ``fire.usd`` and
        ``fire.usda`` side by side keep their own folders)."""
        try:
            return f" for {self.output.name}\n" in (folder / RUN_MARKER).read_text()
        except OSError:
            return False

    def _holds_kept(self, p: Path) -> bool:
        if not self.keep:
            return False
        rp = p.resolve()
        return any(k == rp or rp in k.parents for k in self.keep)

    def commit(self) -> Path:
        """Switch the output to this run's layer and folder (see the module doc)."""
        _pause("vdbs-written")
        tmp_layer = self.output.with_name(f".{self.output.name}.{self.run_id}.tmp{self.output.suffix}")
        try:
            if not self._export_copy().Export(str(tmp_layer), args=_layer_format_args(self.output)):
                raise RuntimeError(f"could not write {tmp_layer}")
            os.chmod(tmp_layer, 0o666 & ~current_umask())
            _pause("layer-written")
            os.replace(tmp_layer, self.output)
        except BaseException:
            tmp_layer.unlink(missing_ok=True)
            raise
        self._committed = True
        _pause("layer-replaced")
        try:
            for p in self._stale():
                if p.is_dir():
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    p.unlink(missing_ok=True)
        except OSError:        # committed already: a leftover is ignored and retried next run
            pass
        _pause("cleaned")
        self._lock.release()
        return self.output

    def discard(self) -> None:
        """Remove what this run wrote (never after its commit) and release the lock."""
        if not self._committed and self._run_dir_made:
            shutil.rmtree(self.run_dir, ignore_errors=True)
        self._lock.release()

    def __enter__(self) -> "OutputLayer":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.discard()
        else:
            self._lock.release()

    def __del__(self):
        lock = getattr(self, "_lock", None)
        if lock is not None:
            lock.release()


def output_time_range(stage: Usd.Stage, start: float, end: float) -> tuple[float, float]:
    """The output layer's start/end time codes for a simulation over ``start``..``end``:
    the input stage's range widened to take the simulation in; where the stage
    authors no start (end) time code, the simulation's own (USD's unauthored 0
    would make the output start at frame 0)."""
    lo = min(float(stage.GetStartTimeCode()), start) if stage.HasAuthoredMetadata("startTimeCode") else start
    hi = max(float(stage.GetEndTimeCode()), end) if stage.HasAuthoredMetadata("endTimeCode") else end
    return lo, hi
