"""Atomic outputs: paths checked before the work, several outputs renamed all or nothing."""

from __future__ import annotations

from pathlib import Path

import pytest

from converters.atomic import StagedOutputs, check_output_paths
from converters.errors import InputError


def test_check_output_paths_accepts_new_and_existing_files(tmp_path: Path) -> None:
    (tmp_path / "old.tum").write_text("old")
    paths = {"-o": tmp_path / "sub" / "new.rrd", "--trajectory": tmp_path / "old.tum"}
    assert check_output_paths(paths) == paths
    assert not (tmp_path / "sub").exists()  # nothing is created by the check


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda d: {"-o": d / "x", "--trajectory": d / "x"}, "the same file as the -o output"),
        (lambda d: {"-o": d}, "is a directory"),
        (lambda d: {"-o": d / "f.txt" / "x.rrd"}, "is a file, not a folder"),
        (lambda d: {"-o": d / "in.log"}, "would overwrite an input"),
    ],
)
def test_check_output_paths_rejects(tmp_path: Path, make: object, problem: str) -> None:
    (tmp_path / "f.txt").write_text("a file")
    (tmp_path / "in.log").write_text("input")
    with pytest.raises(InputError, match=problem):
        check_output_paths(make(tmp_path), (tmp_path / "in.log",))  # type: ignore[operator]


def test_staged_outputs_commit_all_at_once(tmp_path: Path) -> None:
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    with StagedOutputs({"a": a, "b": b}) as staged:
        staged.temp("a").write_text("new a")
        staged.temp("b").write_text("new b")
        assert a.read_text() == "old a" and not b.exists()
        staged.commit()
    assert a.read_text() == "new a" and b.read_text() == "new b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


@pytest.mark.parametrize("exc", [RuntimeError("a later output failed"), KeyboardInterrupt()])
def test_staged_outputs_leave_targets_untouched_on_failure(
    tmp_path: Path, exc: BaseException
) -> None:
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    with pytest.raises(type(exc)), StagedOutputs({"a": a, "b": b}) as staged:
        staged.temp("a").write_text("new a")
        raise exc
    assert a.read_text() == "old a" and not b.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_a_signal_during_the_renames_waits_until_every_target_is_replaced(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SIGINT raised by the first rename is delivered only after the last one."""
    import os
    import signal

    targets = {k: tmp_path / f"{k}.txt" for k in ("a", "b", "c")}
    for p in targets.values():
        p.write_text("old")
    real_replace = os.replace
    calls: list[str] = []

    def replace_and_interrupt(src: str, dst: str) -> None:
        if not calls:
            os.kill(os.getpid(), signal.SIGINT)
        calls.append(str(dst))
        real_replace(src, dst)

    staged = StagedOutputs(dict(targets))
    for k in targets:
        staged.temp(k).write_text("new")
    monkeypatch.setattr(os, "replace", replace_and_interrupt)
    # Python's own SIGINT handler, also where this process was started with SIGINT ignored
    # (a background job of a non-interactive shell)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            staged.commit()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert len(calls) == 3
    assert all(p.read_text() == "new" for p in targets.values())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt", "c.txt"]
