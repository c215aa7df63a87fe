"""``--scheduler SPEC`` -> a ``distributed.Client``.

``SPEC`` is

* ``local:N``: an embedded ``LocalCluster`` of N worker processes with one
  thread each (N >= 1), started for the job and shut down after it; each
  worker's renderer gets ``max(1, cores // N)`` threads so N workers do not
  oversubscribe the machine. It is closed to everyone but the job: TLS with
  certificates made for the run (:func:`usdfire.farm.secure.run_security`),
  listening on 127.0.0.1 only, no dashboard unless asked for;
* ``tls://host:port`` (or ``tcp://``, ``ws://``, ...): a running scheduler, for
  example one started by hand with ``dask scheduler`` and ``dask worker``
  processes on the farm nodes, or by ``dask-jobqueue`` on Slurm/PBS/SGE. The
  client's certificates come from the Dask configuration
  (:mod:`usdfire.farm.secure`); a scheduler that cannot be used is refused in
  one line before anything runs (:mod:`usdfire.farm.probe`).
"""
from __future__ import annotations

import logging
import os
import re
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass

from usdfire.farm.secure import SchedulerRefused  # noqa: F401 - re-exported: what client_for raises

#: environment variable a worker's renderer reads for its thread count
THREADS_ENV = "USDFIRE_RENDER_THREADS"
#: Dask configuration key (ours) of a ``local:N`` cluster's dashboard address
DASHBOARD_KEY = "usdfire.local-dashboard"
#: the only interface a ``local:N`` cluster listens on
LOOPBACK = "127.0.0.1"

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


def timeout_from_config() -> float:
    """Seconds a client waits for a scheduler: Dask's ``distributed.comm.timeouts.connect``."""
    import dask
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), default="seconds"))


def local_dashboard() -> str | None:
    """Where a ``local:N`` cluster serves its dashboard: the Dask configuration key
    ``usdfire.local-dashboard`` (``--dashboard``), e.g. ``127.0.0.1:8787``; None: no dashboard."""
    import dask

    return dask.config.get(DASHBOARD_KEY, None) or None


def start_local(n_workers: int):
    """The embedded cluster of ``local:N``: N one-thread worker processes, all
    comms TLS with certificates made for this run, every listener on 127.0.0.1,
    no dashboard unless :func:`local_dashboard` names one."""
    import dask
    from distributed import LocalCluster

    from usdfire.farm.secure import run_security

    env = {THREADS_ENV: str(local_worker_threads(n_workers))}
    dashboard = local_dashboard()
    # a Dask scheduler and worker serve HTTP pages (task lists, logs, metrics) even
    # without the dashboard: without one asked for they serve none (the nannies hand
    # this configuration to the worker processes they start)
    quiet = {} if dashboard else {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}
    with dask.config.set(quiet):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host=LOOPBACK,
                            protocol="tls://", security=run_security(), dashboard_address=dashboard,
                            silence_logs=logging.ERROR, env=env)


def connect(address: str, timeout: float | None = None):
    """A ``distributed.Client`` of the running scheduler at ``address``, with the
    client's TLS settings from the Dask configuration. Checked first
    (:func:`usdfire.farm.secure.client_context`, :func:`usdfire.farm.probe.probe`),
    so every failure is one :class:`SchedulerRefused` line within ``timeout``
    (default :func:`timeout_from_config`)."""
    from distributed import Client

    from usdfire.farm.probe import probe
    from usdfire.farm.secure import client_context, client_security

    timeout = timeout_from_config() if timeout is None else timeout
    security = client_security()
    t0 = time.monotonic()
    probe(address, client_context(security, address), timeout)
    try:
        return Client(address, security=security, timeout=max(1.0, timeout - (time.monotonic() - t0)))
    except (OSError, TimeoutError, RuntimeError, TypeError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise SchedulerRefused(f"{address}: the Dask client could not connect ({first})") from None


@contextmanager
def client_for(spec: SchedulerSpec, connect_timeout: float | None = None, announce: bool = False):
    """Yield a ``distributed.Client`` for ``spec``; a ``local:N`` cluster lives only
    inside the block (``announce``: one stderr line with its address). A
    scheduler that cannot be used is a :class:`SchedulerRefused`."""
    from distributed import Client

    if spec.is_local:
        cluster = start_local(spec.n_workers)
        try:
            if announce:
                print(f"{spec.text}: scheduler {cluster.scheduler_address} (this machine only, "
                      f"certificates made for this run)", file=sys.stderr)
            with Client(cluster, security=cluster.security) as client:
                yield client
        finally:
            cluster.close()
        return
    client = connect(spec.address, connect_timeout)
    try:
        yield client
    finally:
        client.close()
