"""``usdfire wedge``: simulations (and renders) of a stage with one or more
FireSimulation attributes varied, as tasks on the same cluster as frames.

    DIR/
      wedges.csv                     one row per wedge: values, output layer, status, seconds
      wedges.png                     with --render: one frame per wedge, values written under it
      w00_spread.speed-0.05/
        wedge.usda                   over the input: only the varied opinions (+ stage metadata)
        fire.usda, fire_vdb/         the simulation output over wedge.usda
        frames/frame.0096.png        with --render

Everything that can be wrong with the request (unknown attribute, a value
that does not parse as the attribute's USD type, a value the validation pass
rejects on the composed wedge) is reported before any task runs. The wedge
layers are written by the client (small files); the simulations, and with
``--render`` each wedge's frames after its simulation, are tasks, so the
workers only get paths.
"""
from __future__ import annotations

import csv
import io
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from usdfire.farm.cluster import SchedulerSpec
from usdfire.farm.tasks import Outcome, Task, failure_lines, run_tasks
from usdfire.farm.vary import parse_varies, product, wedge_name

#: (stage_path, image pattern, frames, after task key, task key prefix) -> frame tasks
MakeRenderTasks = Callable[[str, str, list, str, str], list]


@dataclass
class Wedge:
    """One combination of varied values and where its files go."""

    name: str
    texts: dict[str, str]           #: attr -> value as given on the command line
    values: dict[str, object]       #: attr -> value typed by the attribute's USD type
    folder: Path

    @property
    def layer(self) -> Path:
        return self.folder / "wedge.usda"

    @property
    def output(self) -> Path:
        return self.folder / "fire.usda"

    @property
    def frames_pattern(self) -> str:
        return str(self.folder / "frames" / "frame.####.png")

    @property
    def sim_key(self) -> str:
        return f"simulate {self.name}"


@dataclass
class RenderPlan:
    """With ``--render``: which frames, how to make their tasks, which one goes on the sheet."""

    frames: list[int]
    make_tasks: MakeRenderTasks
    sheet_frame: int | None = None


@dataclass
class WedgeResult:
    wedge: Wedge
    status: str = "ok"
    error: str = ""
    simulate_seconds: float = 0.0
    render_seconds: float = 0.0
    frames_done: int = 0
    sheet_image: str | None = None
    outcomes: list[Outcome] = field(default_factory=list)


def plan_wedges(stage_path: str | Path, vary_texts: list[str], out_dir: str | Path,
                sim_path: str | None = None) -> tuple[str, list[Wedge]]:
    """Parse, type and check every wedge; ``(FireSimulation path, wedges)``.

    Raises ``ValueError`` for malformed ``--vary`` text and
    :class:`usdfire.stage.validate.StageError` (naming prim, attribute and
    value) for unknown attributes, unparsable values and rejected wedges.
    """
    from usdfire.stage.problems import StageError
    from usdfire.stage.wedge_layer import check_wedge, typed_values

    varies = parse_varies(vary_texts)
    sim, typed = typed_values(stage_path, sim_path, {v.attr: list(v.texts) for v in varies})
    index = {v.attr: {t: typed[v.attr][i] for i, t in enumerate(v.texts)} for v in varies}
    combos = product(varies)
    width = max(2, len(str(len(combos) - 1)))
    wedges, problems = [], []
    for i, texts in enumerate(combos):
        name = wedge_name(i, texts, width)
        w = Wedge(name, texts, {a: index[a][t] for a, t in texts.items()}, Path(out_dir).resolve() / name)
        problems += check_wedge(stage_path, w.layer, sim, w.values, name)
        wedges.append(w)
    if problems:
        raise StageError(problems)
    return sim, wedges


def simulate_wedge(layer: str, output: str, sim_path: str) -> dict:
    """Task: simulate one wedge layer into ``output`` (atomic, as ``usdfire simulate``)."""
    from usdfire.farm.cluster import apply_thread_limit
    from usdfire.sim import simulate_to_layer

    apply_thread_limit()
    path, report = simulate_to_layer(layer, output, sim_path, progress=False)
    return {"output": str(path), "seconds": dict(report.seconds)}


def wedge_tasks(wedges: list[Wedge], sim: str, render: RenderPlan | None) -> list[Task]:
    """Every wedge's simulation, then (with ``render``) its frames after it."""
    tasks = [Task(w.sim_key, simulate_wedge, (str(w.layer), str(w.output), sim)) for w in wedges]
    if render is not None:
        for w in wedges:
            tasks += render.make_tasks(str(w.output), w.frames_pattern, render.frames, w.sim_key,
                                       f"{w.name} frame")
    return tasks


def collect(wedges: list[Wedge], outcomes: list[Outcome], render: RenderPlan | None) -> list[WedgeResult]:
    """Outcomes grouped per wedge: status, seconds, the sheet frame's image."""
    by_key = {o.key: o for o in outcomes}
    results = []
    for w in wedges:
        r = WedgeResult(w)
        sim = by_key[w.sim_key]
        r.outcomes.append(sim)
        r.simulate_seconds = sim.seconds
        if not sim.ok:
            r.status, r.error = "simulate failed", sim.error
        if render is not None:
            frames = [by_key[k] for k in by_key if k.startswith(f"{w.name} frame ")]
            r.outcomes += frames
            r.render_seconds = sum(o.seconds for o in frames)
            r.frames_done = sum(o.ok for o in frames)
            if sim.ok and r.frames_done < len(frames):
                bad = [o for o in frames if not o.ok]
                r.status, r.error = "render failed", f"{len(bad)} frame(s): {bad[0].key}: {bad[0].error}"
            want = render.sheet_frame if render.sheet_frame is not None else render.frames[-1]
            o = by_key.get(f"{w.name} frame {want}")
            if o is not None and o.ok:
                r.sheet_image = o.value["path"]
        results.append(r)
    return results


def csv_text(results: list[WedgeResult], out_dir: Path) -> str:
    """``wedges.csv``: wedge, one column per varied attribute, layer (relative to
    ``out_dir``), status, seconds (simulation + render task time), the two parts,
    frames written, error."""
    attrs = list(results[0].wedge.texts) if results else []
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(["wedge", *attrs, "layer", "status", "seconds", "simulate_seconds",
                 "render_seconds", "frames", "error"])
    for r in results:
        w = r.wedge
        wr.writerow([w.name, *[w.texts[a] for a in attrs], os.path.relpath(w.output, out_dir),
                     r.status, f"{r.simulate_seconds + r.render_seconds:.2f}",
                     f"{r.simulate_seconds:.2f}", f"{r.render_seconds:.2f}", r.frames_done, r.error])
    return buf.getvalue()


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    tmp.write_text(text)
    os.replace(tmp, path)


def run_wedges(stage_path: str | Path, vary_texts: list[str], out_dir: str | Path,
               sim_path: str | None = None, scheduler: SchedulerSpec | None = None,
               render: RenderPlan | None = None, progress: bool = True) -> list[WedgeResult]:
    """Plan, write the wedge layers, run every task, write ``wedges.csv`` (and
    ``wedges.png`` with ``render``). Bad requests raise before anything is written."""
    from usdfire.stage.wedge_layer import write_wedge_layer

    out_dir = Path(out_dir).resolve()
    sim, wedges = plan_wedges(stage_path, vary_texts, out_dir, sim_path)
    for w in wedges:
        write_wedge_layer(stage_path, w.layer, sim, w.values)
    outcomes = run_tasks(wedge_tasks(wedges, sim, render), scheduler, desc="wedge", unit="task",
                         progress=progress)
    results = collect(wedges, outcomes, render)
    _write_atomic(out_dir / "wedges.csv", csv_text(results, out_dir))
    if render is not None:
        from usdfire.contact_sheet import contact_sheet

        shown = render.sheet_frame if render.sheet_frame is not None else render.frames[-1]
        tiles = [(r.sheet_image, [f"{r.wedge.name}  (frame {shown})"]
                  + [f"{a} = {t}" for a, t in r.wedge.texts.items()]) for r in results]
        contact_sheet(tiles, out_dir / "wedges.png")
    for line in failure_lines(outcomes):
        print(f"  {line}", file=sys.stderr)
    return results
