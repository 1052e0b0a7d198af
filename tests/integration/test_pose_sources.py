"""Poses from a pose topic, the TF tree, odometry or a fixed pose; sensor mounts from TF chains.

The TF logs are made from a sample log with a pose topic: its poses become the chain
``map -> odom -> base_footprint -> base_link -> laser`` (``map -> odom`` a dynamic transform at
2 Hz, ``odom -> base_footprint`` at the pose rate, the rest static), so the grid they map to
must be the pose-topic log's.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np
import pytest

from occfuse.core.tf import TfTree
from occfuse.errors import LogFormatError, UsageError
from occfuse.io.log_writer import yaw_quaternion
from occfuse.io.logs import LogReader
from occfuse.stages.build_config import BuildConfig, MountSection, PoseSection
from occfuse.stages.build_grid import build_grid
from occfuse.stages.poses import load_poses
from occfuse.types import LaserScan, PoseStamped, Transform
from tests.support.bags import write_as
from tests.support.logs import ODOM_T, POSE_T, SCAN_T, TF_T, Item, write_with_occfuse

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
SOURCE = SAMPLES / "normal.mcap"
OFFSET = (0.7, -0.4, 0.3)  # map -> odom: where odometry started, in the map
END_NS = 1_700_000_030_000_000_000  # the first 30 s of the log


def _se2(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, ...]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]


def _inv(a: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return -c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2]


def _tf(stamp: int, parent: str, child: str, pose: tuple[float, ...], static: bool) -> Transform:
    return Transform(stamp, parent, child, (pose[0], pose[1], 0.0), yaw_quaternion(pose[2]), static)


def _source() -> tuple[list[LaserScan], list[PoseStamped], Transform]:
    reader = LogReader(SOURCE)
    scans = [m for _, m in reader.read("/scan", end_ns=END_NS) if isinstance(m, LaserScan)]
    poses = [m for _, m in reader.read("/pose", end_ns=END_NS) if isinstance(m, PoseStamped)]
    laser = next(tr for _, trs in reader.read("/tf_static") for tr in trs if tr.child == "laser")
    return scans, poses, laser


def log_items(
    pose_topic: bool = False,
    tf: bool = False,
    odom: bool = False,
    skip_odom: int = 0,
    laser_frame: str | None = None,
    extra_tf: list[Transform] | None = None,
) -> list[Item]:
    """A laser log whose poses are on a pose topic, on TF, and/or on an odometry topic."""
    scans, poses, laser = _source()
    statics = [_tf(0, "base_footprint", "base_link", (0.0, 0.0, 0.0), True)]
    if laser_frame is None:
        statics.append(dataclasses.replace(laser, parent="base_link"))
    t0 = poses[0].stamp_ns
    items = [Item("/tf_static", TF_T, statics + (extra_tf or []), t0)]
    for scan in scans:
        if laser_frame is not None:
            scan = dataclasses.replace(scan, frame_id=laser_frame)
        items.append(Item("/scan", SCAN_T, scan, scan.stamp_ns))
    for k, p in enumerate(poses):
        if pose_topic:
            items.append(Item("/pose", POSE_T, p, p.stamp_ns))
        if odom:
            items.append(Item("/odom", ODOM_T, p, p.stamp_ns))
        if tf and k >= skip_odom:
            q = p.to_2d()
            odom_pose = _se2(_inv(OFFSET), (q.x, q.y, q.yaw))
            tr = _tf(p.stamp_ns, "odom", "base_footprint", odom_pose, False)
            items.append(Item("/tf", TF_T, [tr], p.stamp_ns))
    if tf:
        for t in range(t0, poses[-1].stamp_ns + 1, 500_000_000):
            items.append(Item("/tf", TF_T, [_tf(t, "map", "odom", OFFSET, False)], t))
    return sorted(items, key=lambda it: it.log_time)


def write_log(path: Path, fmt: str = "mcap", **kw: object) -> Path:
    """:func:`log_items` as an MCAP file, a ROS 1 bag or a rosbag2 sqlite3 folder."""
    items = log_items(**kw)  # type: ignore[arg-type]
    if fmt == "mcap":
        return write_with_occfuse(path, items)
    path.mkdir()
    return write_as(fmt, path, items)


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("poses")
    return {
        "topic": write_log(d / "topic.mcap", pose_topic=True),
        "tf": write_log(d / "tf.mcap", tf=True),
        "odom": write_log(d / "odom.mcap", odom=True),
    }


def _grid(log: Path, **poses: object) -> tuple[np.ndarray, dict[str, object]]:
    config = BuildConfig(poses=PoseSection(**poses))  # type: ignore[arg-type]
    result = build_grid(log, ["laser"], config)
    return result.grid.occupancy, result.grid.meta


def test_the_tf_chain_maps_the_pose_topic_grid(logs: dict[str, Path]) -> None:
    want, meta_topic = _grid(logs["topic"])
    got, meta = _grid(logs["tf"])
    assert meta_topic["poses"]["source"] == "topic"  # type: ignore[index]
    assert meta["poses"] == {"source": "tf", "fixed_frame": "map", "base_frame": "base_link"}
    assert got.shape == want.shape
    # the same poses up to float rounding of the chain: at most a handful of cells differ
    assert np.mean(np.abs(got - want) > 1e-3) < 1e-4
    assert meta["health"]["laser"]["pose_gap"] == meta_topic["health"]["laser"]["pose_gap"]  # type: ignore[index]


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3", "mcap"])
def test_a_bag_with_poses_only_on_tf_maps_the_pose_topic_grid(
    logs: dict[str, Path], tmp_path: Path, fmt: str
) -> None:
    """ROS 1 bags, rosbag2 sqlite3 and MCAP written by rosbags' writers (occfuse's for MCAP):
    the chain map -> odom -> base_footprint -> base_link -> laser, no pose topic."""
    want, _ = _grid(logs["topic"])
    got, meta = _grid(write_log(tmp_path / fmt, fmt, tf=True))
    assert meta["poses"]["source"] == "tf"  # type: ignore[index]
    assert got.shape == want.shape
    assert np.mean(np.abs(got - want) > 1e-3) < 1e-4


def test_odometry_alone_maps_with_a_warning(
    logs: dict[str, Path], caplog: pytest.LogCaptureFixture
) -> None:
    want, _ = _grid(logs["topic"])
    with caplog.at_level(logging.WARNING, logger="occfuse"):
        got, meta = _grid(logs["odom"])
    assert meta["poses"]["source"] == "odom"  # type: ignore[index]
    assert "plain odometry" in caplog.text
    assert np.array_equal(got, want)  # (the sample log's odometry is its pose)


def test_tf_from_odom_warns_that_the_poses_are_odometry(
    logs: dict[str, Path], caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING, logger="occfuse"):
        reader = LogReader(logs["tf"])
        poses = load_poses(reader, PoseSection(source="tf", fixed_frame="odom"))
    assert poses.source.kind == "tf" and poses.source.warning
    assert "plain odometry" in caplog.text
    # odom -> base is the map pose less the offset
    x, y, yaw = poses.track.xy[0, 0], poses.track.xy[0, 1], float(poses.track.yaw[0])
    mx, my, myaw = _se2(OFFSET, (x, y, yaw))
    topic = load_poses(LogReader(logs["topic"]), PoseSection()).track
    assert np.allclose([mx, my], topic.xy[0], atol=1e-9) and abs(myaw - topic.yaw[0]) < 1e-9


def test_readings_outside_the_tf_buffer_are_refused_and_counted(tmp_path: Path) -> None:
    log = write_log(tmp_path / "late_odom.mcap", tf=True, skip_odom=50)
    _, meta = _grid(log)
    _, full = _grid(write_log(tmp_path / "full.mcap", tf=True))
    refused = meta["health"]["laser"]["pose_gap"] - full["health"]["laser"]["pose_gap"]  # type: ignore[index]
    assert refused > 0  # the scans before odometry starts have no pose: never extrapolated


def test_a_laser_in_the_base_frame_needs_no_mount(tmp_path: Path) -> None:
    log = write_log(tmp_path / "base.mcap", pose_topic=True, laser_frame="base_link")
    got, meta = _grid(log)
    assert meta["health"]["laser"]["used"] > 0  # type: ignore[index]
    config = BuildConfig(laser=dataclasses.replace(BuildConfig().laser, mount=MountSection()))
    want = build_grid(log, ["laser"], config).grid.occupancy
    assert np.array_equal(got, want)


def test_a_stationary_sensor_maps_at_the_given_pose(tmp_path: Path) -> None:
    log = write_log(tmp_path / "scans_only.mcap")  # no pose topic, no TF chain, no odometry
    with pytest.raises(UsageError, match="no pose source"):
        _grid(log)
    grid, meta = _grid(log, source="static", static=MountSection(2.0, 3.0, 0.5))
    assert meta["poses"]["source"] == "static"  # type: ignore[index]
    assert (grid < 0.3).any() and (grid > 0.7).any()


def test_mounts_come_from_chains_of_any_depth(tmp_path: Path) -> None:
    # the laser hangs off a bracket on a mast on base_link; the same pose in the end
    _, _, laser = _source()
    lx, ly, lyaw = laser.to_2d().x, laser.to_2d().y, laser.to_2d().yaw
    mast = (0.05, -0.02, 0.2)
    bracket = _se2(_inv(mast), (lx, ly, lyaw))
    extra = [
        _tf(0, "base_link", "mast", mast, True),
        _tf(0, "mast", "bracket", (0.0, 0.0, 0.0), True),
        _tf(0, "bracket", "laser", bracket, True),
    ]
    log = write_log(tmp_path / "deep.mcap", pose_topic=True, laser_frame="laser", extra_tf=extra)
    got, _ = _grid(log)
    want, _ = _grid(write_log(tmp_path / "flat.mcap", pose_topic=True))
    assert np.mean(np.abs(got - want) > 1e-3) < 1e-4


def test_a_broken_tf_tree_is_one_line(tmp_path: Path) -> None:
    extra = [_tf(0, "odom", "base_link", (0.0, 0.0, 0.0), True)]  # base_link has two parents
    log = write_log(tmp_path / "broken.mcap", pose_topic=True, extra_tf=extra)
    with pytest.raises(LogFormatError, match="base_link has two parents"):
        _grid(log)


def test_a_sensor_on_a_moving_joint_is_refused(tmp_path: Path) -> None:
    log = write_log(tmp_path / "moving.mcap", tf=True, laser_frame="odom")
    with pytest.raises(LogFormatError, match="moves on base_link"):
        _grid(log, source="tf")


def test_tf_buffer_interpolates_and_never_extrapolates() -> None:
    trs = [_tf(t * 1_000_000_000, "map", "odom", (float(t), 0.0, 0.1 * t), False) for t in (1, 3)]
    trs.append(_tf(0, "odom", "base_link", (1.0, 0.0, 0.0), True))
    tree = TfTree.from_transforms(trs)
    stamps = np.array([0, 1, 2, 3, 4], np.int64) * 1_000_000_000
    pose, valid = tree.lookup("map", "base_link", stamps)
    assert valid.tolist() == [False, True, True, True, False]
    # at 2 s: map -> odom halfway (2, 0, 0.2), then 1 m along its heading
    assert np.allclose(pose[2], [2.0 + math.cos(0.2), math.sin(0.2), 0.2])
    inverse, _ = tree.lookup("base_link", "map", stamps[2:3])
    assert np.allclose(inverse[0], [-(2.0 * math.cos(0.2)) - 1.0, 2.0 * math.sin(0.2), -0.2])


def test_info_shows_the_tf_tree_the_pose_source_and_the_mounts(logs: dict[str, Path]) -> None:
    from occfuse.stages.info import log_info

    d = log_info(logs["tf"]).to_dict()
    edges = {(e["parent"], e["child"]): e for e in d["tf_tree"]}
    assert set(edges) == {
        ("map", "odom"),
        ("odom", "base_footprint"),
        ("base_footprint", "base_link"),
        ("base_link", "laser"),
    }
    dynamic = edges[("odom", "base_footprint")]
    assert not dynamic["static"] and 5 < dynamic["rate_hz"] < 100
    assert (
        edges[("base_link", "laser")]["static"] and edges[("base_link", "laser")]["rate_hz"] is None
    )
    assert d["pose_source"]["source"] == "tf" and d["pose_source"]["fixed_frame"] == "map"
    (mount,) = d["mounts"]
    assert mount["frame"] == "laser" and "mount" in mount
    assert log_info(logs["topic"]).to_dict()["pose_source"]["topic"] == "/pose"
