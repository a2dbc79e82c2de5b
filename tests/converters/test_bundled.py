"""Tests for converters.bundled and pipeline.inputs."""

from __future__ import annotations

import gzip
import hashlib
import re
from pathlib import Path

import pytest

from converters.bundled import (
    bundled_dir,
    bundled_log_names,
    bundled_log_path,
    bundled_map_path,
    resolve_log,
)
from converters.errors import InputError
from pipeline.inputs import default_output, resolve_log_and_map


def test_bundled_files_exist() -> None:
    assert bundled_map_path().is_file()
    assert bundled_log_names() == [
        "robotdata1",
        "robotdata2",
        "robotdata3",
        "robotdata4",
        "robotdata5",
        "robotdata1_kidnapped_MiaoYu1",
    ]
    for name in bundled_log_names():
        assert bundled_log_path(name).is_file()
    for text in ("SOURCES.md", "README.md", "instruct.txt", "instruct_16831_2017.txt"):
        assert (bundled_dir() / text).is_file()


def test_decompressed_sha256_matches_sources() -> None:
    sources = (bundled_dir() / "SOURCES.md").read_text()
    expected = dict(re.findall(r"^\| (\S+) \| \d+ \| \d+ \| ([0-9a-f]{64}) \|", sources, re.M))
    files = [bundled_map_path()] + [bundled_log_path(n) for n in bundled_log_names()]
    for gz in files:
        rel = gz.relative_to(bundled_dir()).as_posix().removesuffix(".gz")
        digest = hashlib.sha256(gzip.decompress(gz.read_bytes())).hexdigest()
        assert digest == expected[rel], rel


def test_unknown_bundled_name_lists_known() -> None:
    with pytest.raises(InputError, match=r"unknown bundled log .*robotdata1"):
        bundled_log_path("robotdata9")


def test_resolve_log_prefers_existing_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "robotdata1").write_text("O 0 0 0 0\n")
    assert resolve_log("robotdata1") == Path("robotdata1")
    assert resolve_log("robotdata2") == bundled_log_path("robotdata2")
    assert resolve_log("robotdata2.log") == bundled_log_path("robotdata2")
    with pytest.raises(InputError, match="no such file or bundled log"):
        resolve_log("nope.log")


def test_inputs_defaults(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    log, map_file = resolve_log_and_map("robotdata3", None)
    assert log == bundled_log_path("robotdata3")
    assert map_file == bundled_map_path()
    assert default_output(log, ".mcap") == tmp_path / "runs" / "robotdata3.mcap"
    assert default_output(Path("x/y.log"), ".rrd") == tmp_path / "runs" / "y.rrd"
    with pytest.raises(InputError, match="no such map file"):
        resolve_log_and_map("robotdata3", tmp_path / "missing.dat")
