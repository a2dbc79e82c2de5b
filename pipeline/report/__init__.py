"""``mcl report``: summarize a batch's results folder per log and configuration.

Reads every finished run under ``<results>/<config>/<log>/seed-<n>/`` (see ``pipeline.batch``)
and writes, each atomically, into ``<results>/``:

- ``summary.csv`` and ``summary.md``: one row per log and configuration;
- ``plots/trajectories-<log>.png``: every seed's trajectory over the map, one panel per
  configuration (thin before convergence, dashed for runs that did not succeed);
- ``plots/convergence.png``: the time-to-converge distribution of each configuration, one
  panel per log;
- ``comparison.rrd``: all seeds' trajectories on the map (``recordings.comparison``).

The columns:

- success rate over seeds: with truth (``<truth_dir>/<log>.tum``),
  ``mcl.evaluation.truth.truth_metrics``' ``success``; without, the run summary's ``localized``
  verdict (``pipeline.summary``). A failed run counts as not successful;
- time to converge (s from the first scan; median and interquartile range over the runs that
  converged): the truth's convergence time with truth, the filter's ``converged_t_s`` without;
- ATE (m; median over the runs that have one): ``truth_metrics``' ``ate_rmse_m``;
- scan agreement: median over runs of the median scan agreement over the last 80% of scans;
- cross-seed spread (m): ``mcl.evaluation.consistency.median_pairwise_distance_m`` of the
  successful seeds' trajectories after the latest of their convergence times
  (``converged_index``); needs two successful seeds;
- particles: mean over runs of each run's mean particle count; wall: median seconds per run.

Modules: ``runs`` (the finished runs of a results folder), ``summary`` (per log and config),
``render`` (CSV, Markdown), ``plots`` (PNG), ``write`` (all files of a report).
"""
