"""CLI commands: simulate, kidnap, evaluate (issue 5)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import typer


def register(app: typer.Typer, guard: Callable[[Callable[[], Any]], Any]) -> None:
    """Add this module's commands to ``app``; ``guard`` turns known errors into one line."""
