"""The `mcl` command line and the orchestration of converters, filter and recordings.

``pipeline.cli`` holds the thin commands; the orchestration lives beside it: ``inputs``,
``run``, ``summary`` (the verdict), ``progress``, ``config`` (TOML), ``cache`` (range tables),
``trajectory`` (TUM), ``evaluate``, ``simulate``, ``landmark_run``, and the ``batch``,
``report`` and ``calibrate`` packages.
"""
