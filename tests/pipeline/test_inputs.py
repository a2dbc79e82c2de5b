"""Reading a run's input: bundled names, course logs and MCAPs, with or without a map."""

from __future__ import annotations

from pathlib import Path

import pytest

from converters.bundled import bundled_map_path
from converters.convert import convert_log
from converters.errors import InputError
from pipeline.inputs import BagOptions, input_stem, load_input
from tests.recordings._data import small_course_log


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return small_course_log(tmp_path_factory.mktemp("log") / "small.log")


def test_mcap_without_map_needs_map_option(small_log: Path, tmp_path: Path) -> None:
    mcap = tmp_path / "nomap.mcap"
    convert_log(small_log, None, mcap)
    with pytest.raises(InputError, match="no /map topic; give the map with --map"):
        load_input(str(mcap), None, tmp_path)
    loaded = load_input(str(mcap), bundled_map_path(), tmp_path)
    assert loaded.grid.shape == (800, 800)
    with pytest.raises(InputError, match="no such map file"):
        load_input(str(mcap), tmp_path / "missing.dat", tmp_path)


def test_unknown_input(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file or bundled log"):
        load_input("robotdata9", None, tmp_path)


def test_bag_options_are_refused_for_a_course_log(small_log: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="--scan-topic: applies to ROS bags only"):
        load_input(str(small_log), None, tmp_path, BagOptions(scan_topic="/scan"))


def test_a_rosbag2_metadata_file_names_its_folder(tmp_path: Path) -> None:
    assert input_stem(tmp_path / "my_bag" / "metadata.yaml") == "my_bag"
    assert input_stem(tmp_path / "my_bag") == "my_bag"
    assert input_stem(Path("drive.db3")) == "drive" and input_stem(Path("a.bag")) == "a"
