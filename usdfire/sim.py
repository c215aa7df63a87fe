"""Orchestrates one simulation over the frame range: stage in, output layer out.

    inputs = usdfire.stage.read.read("scene.usda")
    simulate_to_layer("scene.usda", "fire.usda")

Order of the solvers (one-way coupling, each reads what the previous wrote):

1. ``surface``: fronts on every surface fuel -> ``Fronts/<fuel>``, ignitionTime;
2. ``flames``: skeletons planted on the burning regions -> ``Flames``;
3. ``voxel``: Voxel-on-Fire on every volume fuel -> ``Burn/<fuel>``, ``Particles``;
4. ``fluid``: stable-fluids smoke/heat driven by the flames and the voxel-fire
   particles (:func:`usdfire.sources.fire_emitters`) -> ``Smoke``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from usdfire import tokens as T
from usdfire.model import OutputSink, SimInputs


class _FrameProgress:
    """An :class:`OutputSink` pass-through that advances a progress bar per new frame written."""

    def __init__(self, sink: OutputSink, desc: str, total: int, enabled: bool):
        self._sink = sink
        self._bar = tqdm(total=total, desc=desc, unit="frame", disable=not enabled, leave=False)
        self._seen: set[float] = set()

    def _tick(self, time) -> None:
        if time is not None and float(time) not in self._seen:
            self._seen.add(float(time))
            self._bar.update(1)

    def curves(self, path, time, *args, **kw):
        self._sink.curves(path, time, *args, **kw)
        self._tick(time)

    def points(self, path, time, *args, **kw):
        self._sink.points(path, time, *args, **kw)
        self._tick(time)

    def volume(self, path, time, *args, **kw):
        self._sink.volume(path, time, *args, **kw)
        self._tick(time)

    def mesh(self, path, time, *args, **kw):
        self._sink.mesh(path, time, *args, **kw)
        self._tick(time)

    def vertex_primvar(self, *args, **kw):
        self._sink.vertex_primvar(*args, **kw)

    def arrival_lattice(self, *args, **kw):
        self._sink.arrival_lattice(*args, **kw)

    def close(self) -> None:
        self._bar.close()


@dataclass
class RunReport:
    """What a run did, for the CLI and the provenance comment."""

    seconds: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)   #: what the run did to the output beyond results

    def lines(self) -> list[str]:
        out = [f"{k}: {v:.2f} s" for k, v in self.seconds.items()]
        out += [f"{k}: {v}" for k, v in self.counts.items()]
        return out + list(self.notes)


def run(inputs: SimInputs, sink: OutputSink, progress: bool = True, params=None) -> RunReport:
    """Run every enabled solver on ``inputs``, pushing results into ``sink``.

    ``params``: the :class:`usdfire.solver_params.RunParams` the stage reader returned
    (:func:`usdfire.stage.read.read_run`); None builds them, checking ``inputs`` first."""
    report = RunReport()
    s = inputs.settings
    n_frames = len(inputs.clock.codes)

    def solve(label: str, fn):
        """Run ``fn(sink)`` behind a progress bar and time it as ``label``."""
        from usdfire.finite import FiniteSink

        bar = _FrameProgress(FiniteSink(sink, label), label, n_frames, progress)
        t0 = time.perf_counter()
        try:
            return fn(bar)
        finally:
            bar.close()
            report.seconds[label] = time.perf_counter() - t0

    if params is None:
        from usdfire.solver_params import build

        params = build(inputs)

    surface_results = {}
    if inputs.fuels:
        from usdfire.surface.pipeline import simulate as simulate_surface

        surface_results = solve("surface fronts", lambda out: simulate_surface(inputs, params.surface, out))
        report.counts["surface fuels"] = len(surface_results)

    flames = None
    if s.flames_enabled and inputs.fuels:      # flames grow on surface fuels (voxel fuels emit particles)
        from usdfire.flames.pipeline import simulate as simulate_flames

        flames = solve("flames", lambda out: simulate_flames(inputs, params.flames, out,
                                                             surface_results or None))

    voxel = None
    if inputs.volumes:
        from usdfire.voxel.pipeline import simulate as simulate_voxel

        voxel = solve("voxel fire", lambda out: simulate_voxel(inputs, params.voxel, out))
        report.counts["voxel fuels"] = len(inputs.volumes)

    if s.fluid_enabled:
        from usdfire.fluid.pipeline import simulate as simulate_fluid
        from usdfire.sources import fire_emitters

        emitters = fire_emitters(inputs, surface_results, flames, voxel)
        solve("stable fluids", lambda out: simulate_fluid(inputs, params.fluid, out, emitters))
    return report


def simulate_to_layer(stage_path: str | Path, output: str | Path, sim_path: str | None = None,
                      progress: bool = True, command: str = "", strict: bool = False,
                      deinstance: bool = False, half: bool = False,
                      force: bool = False) -> tuple[Path, RunReport]:
    """Read ``stage_path``, simulate, and atomically write the output layer ``output``.

    Raises :class:`usdfire.stage.problems.StageError` before anything is written
    when the stage has errors or ``output`` is refused by :mod:`usdfire.stage.guard`.
    ``strict``: UsdValidation findings outside the fire setup are errors too.
    ``deinstance``: instance roots hiding fire opinions are made non-instanceable,
    in the output layer only (:mod:`usdfire.stage.instancing`).
    ``half``: float VDB grids stored as 16-bit halves. The layer and its cache
    folder are committed as one unit (:mod:`usdfire.stage.layers`); a run onto
    an output another run is writing raises :class:`usdfire.stage.layers.OutputBusy`.
    ``force``: run even when the preflight estimate exceeds the available memory.
    """
    from usdfire.stage import instancing
    from usdfire.stage.guard import input_files, output_problems
    from usdfire.stage.layers import OutputLayer, output_time_range
    from usdfire.stage.naming import output_sources
    from usdfire.stage.read import open_stage, read_run
    from usdfire.stage.reproducible import source_date_epoch
    from usdfire.stage.problems import StageError
    from usdfire.stage.write import UsdSink

    stage = open_stage(stage_path)
    files = input_files(stage)
    refused = output_problems(output, stage, files=files)
    deinstanced = instancing.deinstance(stage) if deinstance else []
    try:
        inputs, params = read_run(stage, sim_path, strict=strict, force=force)
    except StageError as exc:             # report the refused output with the stage's errors
        raise StageError(refused + exc.problems) from None
    read_files = [v.file_path for v in inputs.volumes] + [w.field_file for w in inputs.winds]
    if not refused:                       # the resolved fuel VDBs and wind fields, to be sure
        refused = output_problems(output, stage, read_files, files=files)
    if refused:
        raise StageError(refused)
    s = inputs.settings
    provenance = {"seed": s.seed, "frames": f"{s.start_time_code:g}-{s.end_time_code:g}",
                  "simulation": s.path or "(schema defaults)"}
    with OutputLayer(output, stage_path, inputs.stage, provenance, keep=read_files) as out:
        out.set_time_range(*output_time_range(stage, s.start_time_code, s.end_time_code))
        instancing.author_deinstanced(out.stage, deinstanced)
        sink = UsdSink(out, s.path or T.DEFAULT_SIM_PATH, look=s.look, frame_codes=inputs.clock.codes,
                       half=half,
                       sources=output_sources([f.path for f in inputs.fuels + inputs.volumes if f.path]))
        report = run(inputs, sink, progress=progress, params=params)
        for v in inputs.volumes:          # Burn/<fuel> replaces each volume fuel in the viewport
            sink.hide(v.path)
        if source_date_epoch() is None:   # reproducible runs: no wall-clock timings
            out.provenance.update({k: v for k, v in report.seconds.items()})
        report.notes += [f"deinstanced {root}: instanceable = false authored in the output layer "
                         "only (the asset is unchanged)" for root in deinstanced]
        if deinstanced:
            out.provenance["deinstanced"] = ", ".join(deinstanced)
        path = out.commit()
    return path, report

