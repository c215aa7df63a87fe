"""Run a list of small tasks serially in-process or on a Dask cluster.

A :class:`Task` is a function importable on the workers (a module-level
function of ``usdfire`` or ``render``) and small picklable arguments (paths,
numbers, tuples): no stages or arrays travel. A task may name one other task
(``after``) that must succeed first, e.g. a wedge's frames follow its
simulation; the cluster then starts it only when that one is done, and a
failure of the first marks the second as not run.

Faults: a worker lost mid-task costs a retry of that task only (the scheduler
re-runs it elsewhere; ``retries`` more attempts are allowed for an exception
raised by the task itself). The job always runs to the end and returns one
:class:`Outcome` per task, so the caller can list what failed and why.
"""
from __future__ import annotations

import os
import socket
import time
import uuid
from dataclasses import dataclass
from typing import Any, Callable

from usdfire.farm.cluster import SchedulerSpec, client_for


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(*args)``; ``key`` is unique and human readable
    ("frame 12", "simulate w01_spread.speed-0.3"); ``after`` is another task's key."""

    key: str
    fn: Callable[..., Any]
    args: tuple = ()
    after: str | None = None


@dataclass
class Outcome:
    """What became of a task: ``value`` on success, else ``error`` (one line);
    ``seconds`` is the wall time inside the task on the worker (0 if not run)."""

    key: str
    ok: bool
    value: Any = None
    error: str = ""
    seconds: float = 0.0
    worker: str = ""


def call_timed(fn: Callable[..., Any], args: tuple, *after: Any) -> dict:
    """Worker side: run ``fn(*args)``; ``after`` (a dependency's result) only orders the call."""
    t0 = time.perf_counter()
    value = fn(*args)
    return {"value": value, "seconds": time.perf_counter() - t0,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}


def _one_line(exc: BaseException) -> str:
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0] if msg else ''}".rstrip(": ")


def _check(tasks: list[Task]) -> None:
    seen: set[str] = set()
    for t in tasks:
        if t.key in seen:
            raise ValueError(f"duplicate task key {t.key!r}")
        if t.after is not None and t.after not in seen:
            raise ValueError(f"task {t.key!r} runs after {t.after!r}, which is not listed before it")
        seen.add(t.key)


class _Progress:
    """One client-side bar over tasks, with the last and mean per-task time."""

    def __init__(self, total: int, desc: str, unit: str, enabled: bool):
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=desc, unit=unit, disable=not enabled)
        self.times: list[float] = []

    def done(self, outcome: Outcome) -> None:
        if outcome.ok:
            self.times.append(outcome.seconds)
            mean = sum(self.times) / len(self.times)
            self.bar.set_postfix_str(f"{outcome.key}: {outcome.seconds:.1f}s, mean {mean:.1f}s/task",
                                     refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def run_serial(tasks: list[Task], progress: _Progress) -> list[Outcome]:
    """In this process, in list order (a task's ``after`` is always earlier)."""
    out: dict[str, Outcome] = {}
    for t in tasks:
        if t.after is not None and not out[t.after].ok:
            o = Outcome(t.key, False, error=f"not run: {t.after} failed")
        else:
            try:
                r = call_timed(t.fn, t.args)
                o = Outcome(t.key, True, r["value"], seconds=r["seconds"], worker=r["worker"])
            except Exception as exc:  # noqa: BLE001 - reported per task, the job goes on
                o = Outcome(t.key, False, error=_one_line(exc))
        out[t.key] = o
        progress.done(o)
    return [out[t.key] for t in tasks]


def run_on_client(client, tasks: list[Task], progress: _Progress, retries: int = 1) -> list[Outcome]:
    """Submit every task to ``client`` at once (dependencies as futures) and
    collect them as they finish."""
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    futures: dict[str, Any] = {}
    by_future: dict[Any, Task] = {}
    for t in tasks:
        deps = (futures[t.after],) if t.after is not None else ()
        dask_key = "usdfire-" + "".join(c if c.isalnum() or c in "._-" else "-" for c in t.key) + "-" + token
        f = client.submit(call_timed, t.fn, t.args, *deps, key=dask_key, pure=False, retries=retries)
        futures[t.key] = f
        by_future[f] = t
    out: dict[str, Outcome] = {}
    try:
        for f in as_completed(list(futures.values())):
            t = by_future[f]
            if f.status == "finished":
                r = f.result()
                o = Outcome(t.key, True, r["value"], seconds=r["seconds"], worker=r["worker"])
            elif f.status == "error":
                o = Outcome(t.key, False, error=_one_line(f.exception()))
            else:                                   # cancelled or lost with its data
                o = Outcome(t.key, False, error=f"task {f.status} on the cluster")
            out[t.key] = o
            progress.done(o)
    except BaseException:
        client.cancel(list(futures.values()))
        raise
    # a task whose dependency failed errors with the dependency's exception: say so
    for t in tasks:
        if t.after is not None and not out[t.after].ok and not out[t.key].ok:
            out[t.key] = Outcome(t.key, False, error=f"not run: {t.after} failed")
    return [out[t.key] for t in tasks]


def run_tasks(tasks: list[Task], scheduler: SchedulerSpec | None = None, client=None,
              desc: str = "tasks", unit: str = "task", progress: bool = True,
              retries: int = 1) -> list[Outcome]:
    """Run ``tasks``: in-process when neither ``scheduler`` nor ``client`` is
    given, else on that cluster. Returns one :class:`Outcome` per task, in order."""
    _check(tasks)
    if client is None and scheduler is not None:
        with client_for(scheduler, announce=progress) as c:   # connect first: no bar for a job that cannot start
            return run_tasks(tasks, client=c, desc=desc, unit=unit, progress=progress, retries=retries)
    bar = _Progress(len(tasks), desc, unit, progress)
    try:
        if client is not None:
            return run_on_client(client, tasks, bar, retries)
        return run_serial(tasks, bar)
    finally:
        bar.close()


def failure_lines(outcomes: list[Outcome]) -> list[str]:
    """``key: error`` for every failed task."""
    return [f"{o.key}: {o.error}" for o in outcomes if not o.ok]
