"""``mcl batch``: run every log x seed x configuration on Dask and store each run's results.

Jobs are the cross product of logs, seeds and configurations. They run on a Dask cluster: by
default an in-process ``distributed.LocalCluster`` of worker *processes* sized to the machine
(one worker per core, one task thread each, Numba threads per worker = cores // workers, so
the workers never oversubscribe the cores); ``scheduler="tcp://HOST:8786"`` sends the same
jobs to an existing cluster whose workers need only ``pip install`` of this project. The task
(``jobs.run_job``) is a top-level function; it returns its results to the client,
which writes them, so workers need no shared file system (log and map *paths* must be
readable on the workers; bundled log names always are).

Each run is stored under ``<output>/<config>/<log>/seed-<n>/``:

- ``trajectory.tum``: the estimate per scan (TUM: t x y z qx qy qz qw; metres, seconds);
- ``metrics.json``: a ``RunRecord`` (status, worker, wall time and the ``mcl run`` summary);
- ``error.txt``: the error and traceback of a failed run;
- ``recording.rrd``: the run's Rerun recording (``record=True`` only);
- ``done``: written last; a run folder with ``done`` is finished and skipped on a re-run
  (failed runs too, unless ``retry_failed``).

Every file is written atomically (``converters.atomic.atomic_path``). ``<output>/<config>/
spec.json`` keeps what defines the runs of a configuration (the effective config, the scan
slice, the map); resuming into it with other settings is an error. A failing run is recorded
as failed and never stops the batch. At the end the summary (``pipeline.report``) is written.

Modules: ``jobs`` (one run, and running it on a worker), ``store`` (the results folder),
``cluster`` (the Dask cluster), ``runner`` (the batch: plan, skip finished runs, submit, store).
"""
