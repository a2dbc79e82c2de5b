"""Progress bars on stderr (rich): the stages of one run, and the runs of a batch.

Both yield a plain callback, so the orchestration modules never import rich. A bar that is
still open when an error ends the block is removed, so the one-line error stands alone.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

__all__ = ["STAGE_LABELS", "BatchProgress", "Progress", "batch_progress", "console_progress"]

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: e.g. stage "load", "prepare", "filter", "smooth", "write"."""

BatchProgress = Callable[[int, int, int, int], None]
"""``progress(done, failed, total, skipped)``: runs finished (failed included), failed, all
runs of the batch, and runs skipped because they were already finished."""

STAGE_LABELS: dict[str, str] = {
    "load": "reading input",
    "prepare": "preparing map",
    "filter": "filtering",
    "smooth": "smoothing (first run compiles)",
    "write": "writing recording",
    "simulate": "simulating",
    "write_log": "writing log",
}
_PER_STEP = ("filter",)  # stages updated per scan: most updates are skipped


def _columns(*middle: Any) -> tuple[Any, ...]:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        SpinnerColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return (SpinnerColumn(), *middle[:1], BarColumn(), MofNCompleteColumn(), *middle[1:],
            TimeElapsedColumn(), TimeRemainingColumn())  # fmt: skip


@contextlib.contextmanager
def _drawn(bar: Any) -> Iterator[None]:
    """Draw ``bar`` for the block; on an error, drop its tasks first (no stale last frame)."""
    with bar:
        try:
            yield
        except BaseException:
            for task_id in list(bar.task_ids):
                bar.remove_task(task_id)
            raise


@contextlib.contextmanager
def console_progress(
    enabled: bool = True, labels: Mapping[str, str] | None = None
) -> Iterator[Progress]:
    """Yield a ``progress(stage, done, total)`` drawing one rich bar per stage on stderr."""
    if not enabled:
        yield lambda stage, done, total: None
        return
    from rich.console import Console
    from rich.progress import Progress as RichProgress
    from rich.progress import TextColumn

    names = {**STAGE_LABELS, **(labels or {})}
    width = max(len(label) for label in names.values())
    bar = RichProgress(
        *_columns(TextColumn(f"{{task.description:<{width}}}"), TextColumn("{task.fields[rate]}")),
        console=Console(stderr=True),
        transient=False,
        refresh_per_second=8,
    )
    tasks: dict[str, Any] = {}
    last: dict[str, float] = {}

    def update(stage: str, done: int, total: int) -> None:
        task = tasks.get(stage)
        if task is None:
            task = tasks[stage] = bar.add_task(names.get(stage, stage), total=total, rate="")
        now = time.perf_counter()
        if stage in _PER_STEP and done not in (0, total) and now - last.get(stage, 0.0) < 0.1:
            return  # the bar redraws on its own; skip most per-scan updates
        last[stage] = now
        if stage in _PER_STEP:
            speed = bar.tasks[task].speed if done else None
            rate = f"{speed:6.1f} scans/s" if speed else ""
            bar.update(task, completed=done, total=total, rate=rate)
        else:
            bar.update(task, completed=done, total=total)

    with _drawn(bar):
        yield update


@contextlib.contextmanager
def batch_progress(enabled: bool = True) -> Iterator[BatchProgress]:
    """Yield a ``progress(done, failed, total, skipped)`` drawing a rich bar on stderr."""
    if not enabled:
        yield lambda done, failed, total, skipped: None
        return
    from rich.console import Console
    from rich.progress import Progress as RichProgress
    from rich.progress import TextColumn

    bar = RichProgress(
        *_columns(
            TextColumn("runs"),
            TextColumn("{task.fields[failed]} failed, {task.fields[skipped]} already done"),
        ),
        console=Console(stderr=True),
        refresh_per_second=4,
    )
    state: dict[str, Any] = {}

    def update(done: int, failed: int, total: int, skipped: int) -> None:
        task = state.get("task")
        if task is None:
            # the bar starts at the runs already done, so the ETA counts only the new ones
            state["task"] = bar.add_task(
                "runs", total=total, completed=done, failed=failed, skipped=skipped
            )
            return
        bar.update(task, completed=done, total=total, failed=failed, skipped=skipped)

    with _drawn(bar):
        yield update
