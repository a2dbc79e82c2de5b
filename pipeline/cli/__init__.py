"""The `mcl` command line: thin typer commands that parse flags, call the pipeline, print.

One module per command group (``run``: convert, run; ``config``; ``sim``: simulate, kidnap,
evaluate; ``batch``: batch, report; ``calibrate``: calibrate, plot-sensor-model;
``landmarks``: simulate-landmarks, run-landmarks; ``cache``: info, clear). Every command
imports its work when it runs, and option defaults are read from the settings dataclasses
then (``pipeline.cli.defaults``), so importing this package imports no Numba module. Known
input errors print as one line.
"""

from __future__ import annotations

import os

import typer

from pipeline.cli import batch, cache, calibrate, config, landmarks, run, sim

__all__ = ["app", "main", "use_fast_threading_layer"]

app = typer.Typer(
    name="mcl",
    help="Monte Carlo localization for ROS bags and course logs: convert, run, inspect.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain click help: option names stay whole at 80 columns
)

for _module in (run, config, sim, batch, calibrate, landmarks, cache):
    _module.register(app)


def main() -> None:
    """Entry point of the console script."""
    use_fast_threading_layer()
    app(prog_name="mcl")


def use_fast_threading_layer() -> None:
    """Prefer Numba's workqueue threading layer unless the user chose one.

    Results are bit-identical across layers; the OpenMP layer's spinning threads slow down
    runs on few shared cores (``benchmarks/bench_filter.py --layer``).
    """
    os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
