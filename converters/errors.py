"""Errors raised for bad user input (files, flags); the CLI prints them as one line and exits 1."""

from __future__ import annotations


class InputError(Exception):
    """Bad input: the message names the file, the line where known, and the problem, on one line."""

    def __init__(self, path: object, problem: str, line: int | None = None) -> None:
        where = f"{path}:{line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {problem}")
        self.path = path
        self.line = line
        self.problem = problem
