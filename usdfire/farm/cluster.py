"""``--scheduler SPEC`` -> a ``distributed.Client``.

``SPEC`` is

* ``local:N``: an embedded ``LocalCluster`` of N worker processes with one
  thread each (N >= 1), started for the job and shut down after it; each
  worker's renderer gets ``max(1, cores // N)`` threads so N workers do not
  oversubscribe the machine;
* ``tcp://host:port`` (or ``tls://``, ``ws://``, ...): a running scheduler, for
  example one started by hand with ``dask scheduler`` and ``dask worker``
  processes on the farm nodes, or by ``dask-jobqueue`` on Slurm/PBS/SGE.
"""
from __future__ import annotations

import logging
import os
import re
from contextlib import contextmanager
from dataclasses import dataclass

#: environment variable a worker's renderer reads for its thread count
THREADS_ENV = "USDFIRE_RENDER_THREADS"

_ADDRESS = re.compile(r"^(tcp|tls|ws|wss|ucx|inproc)://[^\s/:]+(:\d{1,5})?/?$")


@dataclass(frozen=True)
class SchedulerSpec:
    """A parsed ``--scheduler``: ``n_workers`` for ``local:N``, else ``address``."""

    text: str
    n_workers: int | None = None
    address: str | None = None

    @property
    def is_local(self) -> bool:
        return self.n_workers is not None


def parse_scheduler(text: str) -> SchedulerSpec:
    """``local:N`` or a scheduler address; ``ValueError`` naming the value otherwise."""
    t = (text or "").strip()
    m = re.fullmatch(r"local:(\d+)", t)
    if m:
        n = int(m.group(1))
        if n < 1:
            raise ValueError(f"--scheduler {text!r}: local:N needs N >= 1 worker processes")
        return SchedulerSpec(t, n_workers=n)
    if _ADDRESS.match(t):
        return SchedulerSpec(t, address=t.rstrip("/"))
    raise ValueError(f"--scheduler {text!r}: expected local:N (N worker processes on this machine) "
                     f"or a scheduler address like tcp://host:8786")


def local_worker_threads(n_workers: int, cores: int | None = None) -> int:
    """Renderer threads per worker of a ``local:N`` cluster: the cores shared out, at least 1."""
    cores = cores or len(os.sched_getaffinity(0))
    return max(1, cores // max(1, n_workers))


def apply_thread_limit() -> int | None:
    """In a worker of a ``local:N`` cluster: limit Dr.Jit's thread pool to the
    share the cluster set in :data:`THREADS_ENV` (once per process; no-op
    elsewhere). Returns the limit applied, or None."""
    global _THREADS_APPLIED
    n = os.environ.get(THREADS_ENV)
    if not n or _THREADS_APPLIED:
        return None
    import drjit as dr

    dr.set_thread_count(int(n))
    _THREADS_APPLIED = True
    return int(n)


_THREADS_APPLIED = False


@contextmanager
def client_for(spec: SchedulerSpec, connect_timeout: float = 30.0):
    """Yield a ``distributed.Client`` for ``spec``; a ``local:N`` cluster lives only
    inside the block. A scheduler that cannot be reached is a ``ValueError``."""
    from distributed import Client, LocalCluster

    if spec.is_local:
        env = {THREADS_ENV: str(local_worker_threads(spec.n_workers))}
        cluster = LocalCluster(n_workers=spec.n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR, env=env)
        try:
            with Client(cluster) as client:
                yield client
        finally:
            cluster.close()
        return
    try:
        client = Client(spec.address, timeout=connect_timeout)
    except OSError as exc:
        raise ValueError(f"--scheduler {spec.text}: cannot reach the scheduler ({exc})") from exc
    try:
        yield client
    finally:
        client.close()
