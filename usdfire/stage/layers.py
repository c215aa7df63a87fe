"""The output layer: sublayers the input, holds only the simulation's opinions,
and is written atomically together with its folder of per-frame .vdb files.

Layout next to ``fire.usda``::

    fire.usda          the layer (subLayers = [@./input.usda@])
    fire_vdb/          Smoke.0001.vdb, Burn_Table.0001.vdb, ...

Everything is first written to hidden temporary names in the same folder and
renamed into place only when the whole simulation succeeded; a failed run
removes its temporaries and leaves any previous output untouched. The input
layer is only ever opened for reading.
"""
from __future__ import annotations

import os
import shlex
import shutil
import sys
import tempfile
import time
from pathlib import Path

from pxr import Sdf, Usd, UsdGeom

import usdfire
from usdfire.model import StageInfo


class OutputLayer:
    """An in-memory stage whose root layer becomes ``output``; commit() writes it.

    Use as a context manager: leaving the block with an exception discards
    everything (no half-written layer on disk).
    """

    def __init__(self, output: str | Path, input_path: str | Path, info: StageInfo,
                 provenance: dict | None = None):
        self.output = Path(output).resolve()
        self.input_path = Path(input_path).resolve()
        if self.output == self.input_path:
            raise ValueError(f"output {self.output} would overwrite the input layer")
        self.info = info
        self.provenance = dict(provenance or {})
        self.output.parent.mkdir(parents=True, exist_ok=True)
        self.vdb_dir_name = f"{self.output.stem}_vdb"
        self._tmp_vdb = Path(tempfile.mkdtemp(prefix=f".{self.output.stem}_vdb.", dir=self.output.parent))
        self.layer = Sdf.Layer.CreateAnonymous(".usda")
        self.layer.subLayerPaths.append(str(self.input_path))
        self.stage = Usd.Stage.Open(self.layer)
        self.stage.SetEditTarget(self.layer)
        self._copy_metadata()
        self._committed = False

    # -- metadata -----------------------------------------------------------
    def _copy_metadata(self) -> None:
        info, st = self.info, self.stage
        if info.default_prim:
            st.GetRootLayer().defaultPrim = info.default_prim
        UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y if info.up_axis == "Y" else UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(st, info.meters_per_unit)
        st.SetTimeCodesPerSecond(info.time_codes_per_second)
        st.SetFramesPerSecond(info.time_codes_per_second)
        st.SetStartTimeCode(info.start_time_code)
        st.SetEndTimeCode(info.end_time_code)

    def set_time_range(self, start: float, end: float) -> None:
        self.stage.SetStartTimeCode(start)
        self.stage.SetEndTimeCode(end)

    def _comment(self) -> str:
        # SOURCE_DATE_EPOCH (reproducible-builds convention): a fixed date, so reruns are byte-identical
        epoch = os.environ.get("SOURCE_DATE_EPOCH")
        when = time.gmtime(int(epoch)) if epoch and epoch.isdigit() else time.localtime()
        lines = [f"Written by usdfire {usdfire.__version__} on "
                 f"{time.strftime('%Y-%m-%dT%H:%M:%S%z', when)}.",
                 f"Command: {shlex.join(sys.argv)}",
                 f"Input: {os.path.relpath(self.input_path, self.output.parent)}"]
        lines += [f"{k}: {v}" for k, v in self.provenance.items()]
        return "\n".join(lines)

    # -- files --------------------------------------------------------------
    def vdb_path(self, file_name: str) -> tuple[Path, str]:
        """(temporary path to write now, asset path relative to the final layer)."""
        return self._tmp_vdb / file_name, f"./{self.vdb_dir_name}/{file_name}"

    def commit(self) -> Path:
        """Write the layer and its VDB folder into place atomically (rename)."""
        rel_input = os.path.relpath(self.input_path, self.output.parent)
        self.layer.subLayerPaths[0] = rel_input if rel_input.startswith(".") else f"./{rel_input}"
        self.layer.comment = self._comment()
        self.layer.documentation = "usdfire simulation output (only the simulation's opinions)"
        tmp_layer = self.output.parent / f".{self.output.stem}.tmp{os.getpid()}{self.output.suffix}"
        if not self.layer.Export(str(tmp_layer)):
            raise RuntimeError(f"could not write {tmp_layer}")
        final_vdb = self.output.parent / self.vdb_dir_name
        has_vdbs = any(self._tmp_vdb.iterdir())
        old = None
        if final_vdb.exists():
            old = final_vdb.with_name(f".{final_vdb.name}.old{os.getpid()}")
            final_vdb.rename(old)
        if has_vdbs:
            self._tmp_vdb.rename(final_vdb)
        else:
            self._tmp_vdb.rmdir()
        os.replace(tmp_layer, self.output)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self._committed = True
        return self.output

    def discard(self) -> None:
        if not self._committed:
            shutil.rmtree(self._tmp_vdb, ignore_errors=True)

    def __enter__(self) -> "OutputLayer":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.discard()
