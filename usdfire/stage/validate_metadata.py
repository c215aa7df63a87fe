"""Stage metadata and layers in the validation pass: ``upAxis``, ``metersPerUnit``,
``timeCodesPerSecond`` and the frame range finite and bounded; sublayers that do
not open named by file; file formats this USD build lacks named as such.
"""
from __future__ import annotations

import math
import re

from pxr import Sdf, Usd, UsdGeom

from usdfire import limits
from usdfire.stage.problems import Problem
from usdfire.stage.query import safe_message


def missing_format_note(message: str) -> str:
    """" (...)" naming the file formats this USD build lacks, for a composition error
    about such a file (``.mtlx``, ``.abc``, ...); "" otherwise."""
    from pxr import Sdf

    exts = sorted({m.lower() for m in re.findall(r"@[^@:]*?\.([A-Za-z0-9]+)(?::SDF_FORMAT_ARGS[^@]*)?@",
                                                   message)})
    missing = [e for e in exts if Sdf.FileFormat.FindByExtension(e) is None]
    if not missing:
        return ""
    names = ", ".join(f".{e}" for e in missing)
    return (f" (this USD build has no file format plug-in for {names} files, e.g. usd-core from "
            "PyPI ships without MaterialX and Alembic: what comes from them is skipped)")


def check_metadata(stage: Usd.Stage) -> list[Problem]:
    out = []
    if stage.HasAuthoredMetadata("upAxis"):
        up = stage.GetMetadata("upAxis")
        if up not in ("Y", "Z"):
            out.append(Problem("/", "upAxis", f"value {up!r} is not 'Y' or 'Z' (USD allows only "
                                              "these two, upper case)"))
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    if not (math.isfinite(mpu) and mpu > 0):
        out.append(Problem("/", "metersPerUnit", f"value {mpu!r} must be finite and > 0"))
    fps = float(stage.GetTimeCodesPerSecond())
    lo, hi = limits.TIME_CODES_PER_SECOND
    if not (math.isfinite(fps) and lo <= fps <= hi):
        out.append(Problem("/", "timeCodesPerSecond", f"value {fps!r} must be finite and in "
                                                      f"[{lo:g}, {hi:g}] frames per second"))
    for key, value in (("startTimeCode", stage.GetStartTimeCode()), ("endTimeCode", stage.GetEndTimeCode())):
        if stage.HasAuthoredMetadata(key) and not math.isfinite(float(value)):
            out.append(Problem("/", key, f"value {value!r} must be finite"))
    return out


def check_layers(stage: Usd.Stage) -> list[Problem]:
    """Sublayers that do not open (missing, empty, another format, corrupt) name their file."""
    from usdfire.stage.files import layer_file_problem

    out = []
    seen = set()

    def walk(layer):
        if layer is None or layer.identifier in seen:
            return
        seen.add(layer.identifier)
        for sub in layer.subLayerPaths:
            resolved = layer.ComputeAbsolutePath(sub)
            no_format = missing_format_note(f"@{resolved}@")     # e.g. an .abc this build cannot read
            bad = (Problem(layer.realPath or layer.identifier, "subLayers",
                           f"layer {resolved} cannot be read{no_format}") if no_format
                   else layer_file_problem(resolved, layer.realPath or layer.identifier))
            if bad is None:
                try:
                    child = Sdf.Layer.FindOrOpen(resolved)
                except Exception as exc:  # Tf.ErrorException from the file format
                    bad = Problem(layer.realPath or layer.identifier, "subLayers",
                                  f"layer {resolved} cannot be read: {safe_message(exc)}")
                else:
                    if child is None:
                        bad = Problem(layer.realPath or layer.identifier, "subLayers",
                                      f"layer {resolved} cannot be opened")
                    else:
                        walk(child)
            if bad is not None:
                out.append(bad)

    walk(stage.GetRootLayer())
    return out
