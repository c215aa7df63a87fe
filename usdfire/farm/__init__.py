"""Frames and wedges as tasks on a Dask cluster (``dask.distributed``).

* :mod:`usdfire.farm.cluster`  ``--scheduler SPEC`` (``local:N`` or ``tcp://host:port``)
  -> a connected ``distributed.Client``;
* :mod:`usdfire.farm.tasks`    a list of small tasks (a function importable on the
  workers and small picklable arguments: paths, numbers) run serially in-process
  or on the cluster, with retries, one progress bar and a list of failures;
* :mod:`usdfire.farm.worker_cache` per-process cache so a worker opens a stage once
  and serves many frames from it;
* :mod:`usdfire.farm.frames`   which frames still need rendering (resume /
  ``--overwrite``) and atomic image writes (temp file + rename);
* :mod:`usdfire.farm.vary`     ``--vary ATTR=v1,v2`` text -> lists, the Cartesian
  product, wedge names;
* :mod:`usdfire.farm.wedge`    the ``usdfire wedge`` job: per-wedge layers,
  simulations and renders as tasks, ``wedges.csv``, ``wedges.png``;
* the labelled contact sheet of a wedge: :mod:`usdfire.contact_sheet` (Pillow).

Nothing here imports ``pxr`` or ``mitsuba``: USD work is delegated to
:mod:`usdfire.stage`, rendering to the frame task of :mod:`usdfire.render_job` handed in by the
caller (the renderer depends on neither). Workers get
paths and small arguments, never pickled stages or arrays, and read and write
the shared file system as farm nodes do.
"""
