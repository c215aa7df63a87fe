"""The output-path guard: ``usdfire simulate`` never writes over anything it reads.

:func:`output_problems` is called before anything is written and returns one
:class:`~usdfire.stage.validate.Problem` per reason to refuse an output path:

* an extension USD cannot write as a layer: only ``.usda``, ``.usdc`` and
  ``.usd`` are accepted (``-o fire.abc``, ``-o fire.txt``, ``-o out/fire``,
  ``-o fire.usdz`` are refused; ``.usdz`` packages are read-only for Sdf), and an
  output that is an existing folder;
* the input's root layer, any layer of its layer stack (sublayers), or any
  layer it references or payloads, at any depth (``UsdUtils.ComputeAllDependencies``
  and ``Usd.Stage.GetUsedLayers``);
* any other file the input uses: asset paths such as fuel ``.vdb`` fields,
  ``fire:wind:file`` wind fields, textures;
* an output whose cache folder already holds any of those files: the
  ``<output stem>_vdb`` folder beside it, or any ``<output stem>_vdb.*`` per-run
  folder (committing the output replaces such folders).

Paths are compared after resolving symbolic links, so a link to the asset is
refused like the asset itself.
"""
from __future__ import annotations

import os
from pathlib import Path

from pxr import Usd, UsdUtils

from usdfire.stage.problems import Problem

#: extensions an ``Sdf.Layer`` can be exported to
WRITABLE_EXTENSIONS = (".usda", ".usdc", ".usd")


def _real(path: str | Path) -> str:
    return os.path.realpath(os.fspath(path))


def input_files(stage: Usd.Stage) -> dict[str, str]:
    """{real path: what it is} for every file the composed ``stage`` reads."""
    root = stage.GetRootLayer()
    files: dict[str, str] = {}

    def add(path: str, role: str) -> None:
        if path:
            files.setdefault(_real(path), role)

    add(root.realPath, "the input's root layer")
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        add(layer.realPath, "a layer of the input's layer stack (a sublayer)")
    for layer in stage.GetUsedLayers():
        add(layer.realPath, "a layer the input references or payloads")
    if root.realPath:
        try:
            layers, assets, _unresolved = UsdUtils.ComputeAllDependencies(root.realPath)
        except Exception:     # a dependency USD cannot read (Tf.ErrorException): the validation pass names it
            layers, assets = [], []
        for layer in layers:
            add(layer.realPath, "a layer the input references or payloads")
        for asset in assets:
            add(asset, "a file the input reads (an asset path: a VDB field, a texture, ...)")
    return files


def _cache_folders(output: Path) -> list[Path]:
    parent = output.parent
    found = [parent / f"{output.stem}_vdb"]
    if parent.is_dir():
        found += sorted(p for p in parent.glob(f"{output.stem}_vdb.*") if p.is_dir())
    return found


def output_problems(output: str | Path, stage: Usd.Stage, extra_inputs=(),
                    files: dict[str, str] | None = None) -> list[Problem]:
    """Reasons not to write the simulation layer to ``output`` over ``stage``.

    ``extra_inputs``: more files the run reads (e.g. the resolved fuel VDBs and
    wind files of :class:`usdfire.model.SimInputs`), named "a file the fire setup reads".
    ``files``: :func:`input_files` of ``stage`` when the caller has it already.
    """
    out = Path(output)
    where = str(output)
    problems: list[Problem] = []
    if out.suffix.lower() not in WRITABLE_EXTENSIONS:
        got = f"extension {out.suffix!r}" if out.suffix else "no extension"
        problems.append(Problem(where, "", f"output has {got}: USD writes layers only as "
                                           f"{', '.join(WRITABLE_EXTENSIONS)} (e.g. -o fire.usda)"))
    if out.is_dir():
        problems.append(Problem(where, "", "output is an existing folder; name a layer file in it "
                                           "(e.g. -o folder/fire.usda)"))
    files = dict(input_files(stage) if files is None else files)
    for path in extra_inputs:
        if path:
            files.setdefault(_real(path), "a file the fire setup reads (a fuel VDB or a wind field)")
    real_out = _real(out)
    if real_out in files:
        problems.append(Problem(where, "", f"output is {files[real_out]}; writing it would change "
                                           "the input. Choose another output path"))
    for folder in _cache_folders(out):
        real_dir = _real(folder)
        inside = sorted(p for p in files if p.startswith(real_dir + os.sep))
        if inside:
            problems.append(Problem(where, "", f"the output's cache folder {folder} holds input files "
                                               f"({inside[0]}{' and more' if len(inside) > 1 else ''}); "
                                               "writing the output would replace that folder. Choose "
                                               "another output name"))
    return problems
