"""Atomic output: write to temporary files beside the targets, rename them into place when done.

``atomic_path`` does it for one file; ``StagedOutputs`` for several, all or nothing, after
``check_output_paths`` has checked every target before the work starts.
"""

from __future__ import annotations

import contextlib
import os
import signal
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds.

    The parent folder is created. On any error the temporary file is removed, so a failed
    write leaves neither a partial output nor a stray temporary file.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def check_output_paths(
    outputs: dict[str, Path], inputs: tuple[Path | None, ...] = ()
) -> dict[str, Path]:
    """Raise InputError unless every output can be written: a file, not a folder, writable.

    No two outputs may be the same file, and none may be one of ``inputs``. Return the
    outputs unchanged. Checked before any work, so that a bad path never costs a run.
    """
    from converters.errors import InputError

    seen: dict[Path, str] = {}
    sources = {Path(p).resolve() for p in inputs if p is not None}
    for what, path in outputs.items():
        path = Path(path)
        if path.name in ("", ".", ".."):
            raise InputError(path, f"{what}: not a file name")
        real = path.resolve()
        if real in seen:
            raise InputError(path, f"{what}: the same file as the {seen[real]} output")
        if real in sources:
            raise InputError(path, f"{what}: would overwrite an input of this run")
        seen[real] = what
        if path.is_dir():
            raise InputError(path, f"{what}: is a directory, not a file")
        if path.exists() and not os.access(path, os.W_OK):
            raise InputError(path, f"{what}: not writable")
        parent = real.parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            raise InputError(path, f"{what}: {parent} is a file, not a folder")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise InputError(path, f"{what}: folder {parent} is not writable")
    return outputs


class StagedOutputs:
    """Write several outputs all or nothing: temporaries beside the targets, renamed at the end.

    ``temp(key)`` returns a fresh temporary path beside ``targets[key]`` (its suffix kept, so
    that writers that look at it are not surprised); ``commit()`` renames every written
    temporary onto its target; leaving the ``with`` block on an error (or a signal) removes
    them all, so the targets hold exactly what they held before.
    """

    def __init__(self, targets: dict[str, Path]) -> None:
        self.targets = {k: Path(v) for k, v in targets.items()}
        self._temps: dict[str, Path] = {}

    def temp(self, key: str) -> Path:
        """Return a new temporary path for output ``key`` (created empty beside the target)."""
        out = self.targets[key]
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{out.name}.", suffix=f".tmp{out.suffix}", dir=out.parent
        )
        os.close(fd)
        self._temps[key] = Path(tmp)
        return Path(tmp)

    def commit(self) -> dict[str, Path]:
        """Rename every written temporary onto its target; return key -> target written.

        SIGINT and SIGTERM wait until the renames are done (they are delivered right after),
        so a signal cannot leave some targets new and others old.
        """
        done: dict[str, Path] = {}
        with signals_held():
            for key, tmp in list(self._temps.items()):
                os.chmod(tmp, 0o644)
                os.replace(tmp, self.targets[key])
                del self._temps[key]
                done[key] = self.targets[key]
        return done

    def discard(self) -> None:
        """Remove every temporary not yet renamed."""
        for tmp in self._temps.values():
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        self._temps.clear()

    def __enter__(self) -> StagedOutputs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.discard()


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Defer SIGINT and SIGTERM to the end of the block, then deliver the first one.

    Python runs signal handlers in the main thread: elsewhere the block is a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def defer(signum: int, frame: object) -> None:
        pending.append(signum)

    old = {s: signal.signal(s, defer) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        if pending:
            signal.raise_signal(pending[0])
