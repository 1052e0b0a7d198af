"""Fixtures shared by every kind of test: the sample log written by independent writers.

The writers and the known values are in :mod:`tests.support.logs`; each fixture writes its log
into the test's own ``tmp_path``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.logs import (
    Item,
    foxglove_items,
    sample_items,
    scan_items,
    write_foxglove_json,
    write_foxglove_protobuf,
    write_with_mcap_ros2,
    write_with_occfuse,
    write_with_rosbags,
)


@pytest.fixture
def items() -> list[Item]:
    """The sample log's messages and their known values."""
    return sample_items()


@pytest.fixture
def occfuse_log(tmp_path: Path) -> Path:
    """The sample log written by occfuse's LogWriter."""
    return write_with_occfuse(tmp_path / "occfuse.mcap", sample_items())


@pytest.fixture
def rosbag2_mcap_bag(tmp_path: Path) -> Path:
    """The sample log as a rosbag2 folder (metadata.yaml + .mcap) written by rosbags."""
    return write_with_rosbags(tmp_path / "bag", sample_items())


@pytest.fixture
def mcap_ros2_log(tmp_path: Path) -> Path:
    """The sample log written by mcap-ros2-support."""
    return write_with_mcap_ros2(tmp_path / "mcap_ros2.mcap", sample_items())


@pytest.fixture
def foxglove_json_log(tmp_path: Path) -> Path:
    """The Foxglove-typed sample messages as Foxglove JSON."""
    return write_foxglove_json(tmp_path / "fox_json.mcap", foxglove_items())


@pytest.fixture
def foxglove_protobuf_log(tmp_path: Path) -> Path:
    """The Foxglove-typed sample messages as Foxglove protobuf."""
    return write_foxglove_protobuf(tmp_path / "fox_pb.mcap", foxglove_items())


@pytest.fixture
def chunked_log(tmp_path: Path) -> Path:
    """120 scans and 120 poses in a log of many small chunks (about 12 messages each)."""
    return write_with_occfuse(tmp_path / "chunked.mcap", scan_items(120), chunk_size=2048)
