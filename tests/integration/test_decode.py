"""Decoding and normalising: the same known values from logs written by four different writers.

ROS 2 CDR written by occfuse's LogWriter, by rosbags (a rosbag2 bag folder) and by
mcap-ros2-support; Foxglove JSON and protobuf written with the plain mcap writer. The reverse
check reads occfuse's files with mcap-ros2-support, an independent CDR decoder.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from occfuse.errors import DecodeError, LogFormatError
from occfuse.io import decode as dec
from occfuse.io.logs import LogReader
from occfuse.types import CameraInfo, Image, LaserScan, PoseStamped, RangeReading, Transform
from tests.support.logs import (
    CIMG_T,
    IMG_T,
    SCAN_T,
    TF_T,
    Item,
    assert_same_value,
    foxglove_items,
    textured_image,
    write_with_occfuse,
)

#: The sample log from three independent ROS 2 writers (fixtures of tests/conftest.py).
ROS_LOGS = ["occfuse_log", "rosbag2_mcap_bag", "mcap_ros2_log"]


def assert_like_jpeg_of(got: np.ndarray, want: np.ndarray) -> None:
    """``got`` is ``want`` through JPEG at quality 95: same shape, close pixels."""
    assert got.shape == want.shape and got.dtype == np.uint8
    diff = np.abs(got.astype(int) - want.astype(int))
    assert diff.mean() < 6.0  # small everywhere but at the checker's hard edges
    assert np.median(diff) <= 2


def read_all(path: Path, **kw: object) -> list[tuple[str, object]]:
    with LogReader(path) as log:
        return list(log.read(**kw))


# ---------------------------------------------------------------------------------------------
# ROS 2 CDR from three writers.


@pytest.mark.parametrize("log_fixture", ROS_LOGS)
def test_ros2_logs_from_three_writers_read_back_the_known_values(
    log_fixture: str, request: pytest.FixtureRequest, items: list[Item]
) -> None:
    got = read_all(request.getfixturevalue(log_fixture))
    assert [t for t, _ in got] == [it.topic for it in items]
    for (_, value), it in zip(got, items, strict=True):
        assert_same_value(value, it.value, f"{it.topic}@{it.log_time}")


@pytest.mark.parametrize("log_fixture", ROS_LOGS)
def test_topics_report_types_kinds_and_counts(
    log_fixture: str, request: pytest.FixtureRequest, items: list[Item]
) -> None:
    with LogReader(request.getfixturevalue(log_fixture)) as log:
        topics = log.topics()
        assert log.profile == "ros2"
    want = {it.topic: it.msgtype for it in items}
    assert {t: info.msgtype for t, info in topics.items()} == want
    assert topics["/scan"].count == 3
    assert topics["/scan"].kind == "laser"
    assert topics["/sonar"].kind == "sonar"
    assert topics["/amcl_pose"].kind == "pose"
    assert topics["/odom"].kind == "odom"  # (plain odometry: a kind of its own)
    assert topics["/camera/image_raw"].kind == "image"
    assert topics["/camera/camera_info"].kind == "camera_info"
    assert topics["/tf_static"].kind == "tf"
    assert all(info.message_encoding == "cdr" for info in topics.values())
    assert all(info.schema_encoding == "ros2msg" for info in topics.values())


@pytest.mark.parametrize("log_fixture", ROS_LOGS)
def test_images_decode_to_bgr(log_fixture: str, request: pytest.FixtureRequest) -> None:
    bgr = textured_image()
    topics = ["/camera/image/compressed", "/camera/image_raw", "/camera/image_mono"]
    got = dict(read_all(request.getfixturevalue(log_fixture), topics=topics))
    jpeg, raw, mono = (got[t] for t in topics)
    assert isinstance(jpeg, Image) and jpeg.encoding == "jpeg"
    assert jpeg.bgr.shape == (48, 64, 3) and jpeg.bgr.dtype == np.uint8
    assert_like_jpeg_of(jpeg.bgr, bgr)
    np.testing.assert_array_equal(raw.bgr, bgr)  # rgb8, lossless
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(mono.bgr, np.dstack([gray] * 3))


def test_tf_static_transforms_are_static_and_tf_ones_are_not(tmp_path: Path) -> None:
    tr = Transform(5_000, "odom", "base_link", (1.0, 2.0, 0.0), (0.0, 0.0, 0.0, 1.0), False)
    items = [
        Item("/tf", TF_T, [tr], 5_000),
        Item(
            "/tf_static",
            TF_T,
            [Transform(6_000, "a", "b", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), True)],
            6_000,
        ),
    ]
    got = read_all(write_with_occfuse(tmp_path / "tf.mcap", items))
    assert [v[0].static for _, v in got] == [False, True]
    assert_same_value(got[0][1], [tr])


def test_zero_header_stamp_falls_back_to_log_time(tmp_path: Path) -> None:
    scan = LaserScan(0, "laser", 0.0, 0.5, 0.1, 5.0, np.ones(3, np.float32))
    got = read_all(write_with_occfuse(tmp_path / "z.mcap", [Item("/scan", SCAN_T, scan, 777)]))
    assert got[0][1].stamp_ns == 777
    assert got[0][1].intensities is None  # an empty intensities array means none


# ---------------------------------------------------------------------------------------------
# mcap-ros2-support as an independent reader of occfuse's files.


@pytest.mark.filterwarnings("ignore::DeprecationWarning:mcap_ros2.reader")
def test_mcap_ros2_reads_occfuse_files_to_the_same_values(
    occfuse_log: Path, items: list[Item]
) -> None:
    from mcap_ros2.reader import read_ros2_messages

    msgs = list(read_ros2_messages(str(occfuse_log)))
    assert [m.channel.topic for m in msgs] == [it.topic for it in items]
    assert [m.log_time_ns for m in msgs] == [it.log_time for it in items]
    for m, it in zip(msgs, items, strict=True):
        assert m.schema.name == it.msgtype
        # occfuse's normalisers only read attributes, so they run on mcap_ros2's objects too
        value = dec.NORMALISERS[it.msgtype](m.ros_msg, m.log_time_ns, m.channel.topic)
        assert_same_value(value, it.value, f"{it.topic}@{it.log_time}")
    # and a few fields checked by hand, independent of occfuse's code
    scan_msg, scan = msgs[1].ros_msg, items[1].value
    assert scan_msg.header.frame_id == "laser"
    assert scan_msg.header.stamp.sec * 10**9 + scan_msg.header.stamp.nanosec == scan.stamp_ns
    np.testing.assert_array_equal(np.asarray(scan_msg.ranges, np.float32), scan.ranges)
    assert scan_msg.angle_max == pytest.approx(-1.5 + 0.25 * 10)
    odom = next(m.ros_msg for m in msgs if m.channel.topic == "/odom")
    assert odom.child_frame_id == "base_link"
    tf = msgs[0].ros_msg.transforms
    assert [t.child_frame_id for t in tf] == ["laser", "camera"]
    assert tf[1].transform.rotation.z == pytest.approx(math.sin(math.pi / 4))


def test_tf_static_channel_is_latched_for_ros2_tools(occfuse_log: Path) -> None:
    from mcap.reader import make_reader

    with occfuse_log.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    ch = next(c for c in summary.channels.values() if c.topic == "/tf_static")
    assert "durability: 1" in ch.metadata["offered_qos_profiles"]


# ---------------------------------------------------------------------------------------------
# Foxglove JSON and protobuf.


def foxglove_expected(item: Item, json: bool) -> object:
    """What a Foxglove message of ``item`` normalises to (Foxglove has fewer fields)."""
    v, t = item.value, item.msgtype
    if t == SCAN_T:
        ranges = v.ranges.copy()
        if json:  # JSON has no inf: written as null, read as nan
            ranges[~np.isfinite(ranges)] = np.nan
        return LaserScan(
            v.stamp_ns,
            v.frame_id,
            v.angle_min,
            v.angle_increment,
            0.0,
            math.inf,
            ranges,
            v.intensities,
        )
    if t in (IMG_T, CIMG_T):
        return v
    if isinstance(v, PoseStamped):
        return PoseStamped(v.stamp_ns, v.frame_id, v.position, v.orientation)
    if isinstance(v, CameraInfo):
        return v
    return v  # transforms: all fields carried


@pytest.mark.parametrize("encoding", ["json", "protobuf"])
def test_foxglove_logs_read_back_the_known_values(
    encoding: str, request: pytest.FixtureRequest
) -> None:
    items = foxglove_items()
    path = request.getfixturevalue(f"foxglove_{encoding}_log")
    with LogReader(path) as log:
        topics = log.topics()
        got = list(log.read())
    assert topics["/scan"].msgtype == "foxglove.LaserScan"
    assert topics["/scan"].kind == "laser"
    assert topics["/tf_static"].kind == "tf"
    assert topics["/camera/image/compressed"].kind == "image"
    assert topics["/camera/camera_info"].kind == "camera_info"
    assert {info.message_encoding for info in topics.values()} == {encoding}
    assert [t for t, _ in got] == [it.topic for it in items]
    for (_, value), it in zip(got, items, strict=True):
        assert_same_value(
            value,
            foxglove_expected(it, encoding == "json"),
            f"{it.topic}@{it.log_time}",
            approx=True,
        )
    assert_like_jpeg_of(dict(got)["/camera/image/compressed"].bgr, textured_image())
    np.testing.assert_array_equal(dict(got)["/camera/image_raw"].bgr, textured_image())


def test_protobuf_default_fields_read_as_zero_and_identity(tmp_path: Path) -> None:
    """proto3 leaves default-valued fields out; they must read as 0 and an identity rotation."""
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from mcap.writer import Writer

    from tests.support.logs import file_descriptor_set

    tfs = FrameTransforms()
    tr = tfs.transforms.add()
    tr.parent_frame_id, tr.child_frame_id = "base_link", "laser"
    tr.timestamp.seconds, tr.timestamp.nanos = 3, 4
    tr.translation.x = 0.5  # y, z default: absent on the wire
    pose = PoseInFrame(frame_id="map")  # no timestamp, no pose at all
    path = tmp_path / "defaults.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        for topic, msg in (("/tf", tfs), ("/pose", pose)):
            sid = w.register_schema(
                msg.DESCRIPTOR.full_name,
                "protobuf",
                file_descriptor_set(type(msg)).SerializeToString(),
            )
            cid = w.register_channel(topic, "protobuf", sid)
            w.add_message(cid, 10, msg.SerializeToString(), 10)
        w.finish()
    got = dict(read_all(path))
    assert_same_value(
        got["/tf"],
        [
            Transform(
                3_000_000_004, "base_link", "laser", (0.5, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), False
            )
        ],
    )
    assert_same_value(got["/pose"], PoseStamped(10, "map", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)))


# ---------------------------------------------------------------------------------------------
# Damaged messages and small helpers.


def _log_with_a_bad_message(tmp_path: Path) -> Path:
    """Two good scans around one whose CDR bytes are cut short (its chunk CRC is fine)."""
    from occfuse.io.log_writer import LogWriter

    path = tmp_path / "badmsg.mcap"
    scan = LaserScan(1_000, "laser", 0.0, 0.1, 0.1, 5.0, np.ones(50, np.float32))
    with LogWriter(path) as w:
        w.write_scan("/scan", scan, 1_000)
        cid = w.channel("/scan", SCAN_T)
        w._writer.add_message(cid, 2_000, b"\x00\x01\x00\x00\x05", 2_000)
        w.write_scan("/scan", dataclasses.replace(scan, stamp_ns=3_000), 3_000)
    return path


def test_undecodable_message_raises_decode_error_naming_topic_and_time(tmp_path: Path) -> None:
    path = _log_with_a_bad_message(tmp_path)
    with LogReader(path) as log, pytest.raises(DecodeError) as err:
        list(log.read("/scan"))
    msg = str(err.value)
    assert str(path) in msg and "/scan" in msg and "2000 ns" in msg and "--salvage" in msg
    assert isinstance(err.value, LogFormatError)


def test_salvage_skips_and_counts_undecodable_messages(tmp_path: Path) -> None:
    with LogReader(_log_with_a_bad_message(tmp_path), salvage=True) as log:
        got = list(log.read("/scan"))
        assert [v.stamp_ns for _, v in got] == [1_000, 3_000]
        assert log.salvage_report.undecodable == 1
        assert "1 undecodable" in log.salvage_report.summary()


def test_unsupported_message_encoding_is_a_log_format_error(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "cbor.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel("/x", "cbor", 0)
        w.add_message(cid, 1, b"\xa0", 1)
        w.finish()
    with LogReader(path) as log, pytest.raises(LogFormatError, match="cbor"):
        list(log.read())


@pytest.mark.parametrize(
    ("name", "want"),
    [
        ("sensor_msgs/LaserScan", "sensor_msgs/msg/LaserScan"),
        ("sensor_msgs::msg::LaserScan", "sensor_msgs/msg/LaserScan"),
        ("sensor_msgs/msg/LaserScan", "sensor_msgs/msg/LaserScan"),
        ("foxglove.LaserScan", "foxglove.LaserScan"),
    ],
)
def test_normalise_type_name(name: str, want: str) -> None:
    assert dec.normalise_type_name(name) == want


def test_cdr_header_reads_the_header_without_decoding(occfuse_log: Path) -> None:
    with LogReader(occfuse_log) as log:
        raws = list(log.raw_messages(["/scan", "/sonar", "/camera/image_raw"]))
        decoded = [m for _, m in log.read(["/scan", "/sonar", "/camera/image_raw"])]
    assert all(dec.header_first(r.msgtype) for r in raws)
    heads = [dec.cdr_header(r.data) for r in raws]
    assert [h[0] for h in heads if h] == [m.stamp_ns for m in decoded]
    assert [h[1] for h in heads if h] == [
        "laser",
        "sonar_0",
        "laser",
        "sonar_1",
        "laser",
        "sonar_2",
        "camera",
    ]
    assert not dec.header_first("tf2_msgs/msg/TFMessage")
    assert dec.cdr_header(b"\x00\x01") is None


def test_decode_image_rejects_bad_bytes() -> None:
    from occfuse.imaging import decode_image

    with pytest.raises(DecodeError):
        decode_image(Image(1, "camera", "jpeg", b"not a jpeg"))
    with pytest.raises(DecodeError, match="needs"):
        decode_image(Image(1, "camera", "rgb8", b"\x00" * 10, 4, 4, 12))
    with pytest.raises(DecodeError, match="unsupported"):
        decode_image(Image(1, "camera", "yuv422", b"\x00" * 32, 4, 4, 8))


def test_decode_raw_image_with_padded_rows() -> None:
    from occfuse.imaging import decode_image

    bgr = textured_image(6, 5)
    padded = np.zeros((6, 5 * 3 + 4), np.uint8)
    padded[:, :15] = bgr.reshape(6, 15)
    out = decode_image(Image(1, "camera", "bgr8", padded.tobytes(), 5, 6, 19))
    np.testing.assert_array_equal(out, bgr)
    mono16 = (np.arange(30, dtype="<u2").reshape(6, 5) * 2000).astype("<u2")
    out16 = decode_image(Image(1, "camera", "mono16", mono16.tobytes(), 5, 6, 10))
    np.testing.assert_array_equal(out16[:, :, 0], (mono16 >> 8).astype(np.uint8))
    # is_bigendian: the same pixels in the other byte order
    big = mono16.astype(">u2").tobytes()
    out_big = decode_image(Image(1, "camera", "mono16", big, 5, 6, 10, big_endian=True))
    np.testing.assert_array_equal(out_big, out16)


_RANGE_IDL = """\
================================================================================
IDL: sensor_msgs/msg/Range
// generated from rosidl_adapter/resource/msg.idl.em
#include "std_msgs/msg/Header.idl"

module sensor_msgs {
  module msg {
    module Range_Constants {
      const uint8 ULTRASOUND = 0;
      const uint8 INFRARED = 1;
    };
    @verbatim (language="comment", text="Single range reading from an active ranger.")
    struct Range {
      std_msgs::msg::Header header;
      uint8 radiation_type;
      float field_of_view;
      float min_range;
      float max_range;
      float range;
    };
  };
};
================================================================================
IDL: std_msgs/msg/Header
#include "builtin_interfaces/msg/Time.idl"

module std_msgs {
  module msg {
    struct Header {
      builtin_interfaces::msg::Time stamp;
      string frame_id;
    };
  };
};
================================================================================
IDL: builtin_interfaces/msg/Time
module builtin_interfaces {
  module msg {
    struct Time {
      int32 sec;
      uint32 nanosec;
    };
  };
};
"""


def test_ros2idl_schemas_with_includes_decode(tmp_path: Path) -> None:
    """rosbag2 embeds rosidl .idl files, ``#include`` lines and all."""
    from mcap.writer import Writer

    from tests.support.logs import RANGE_T, humble_store

    reading = RangeReading(12_000_000_001, "sonar_3", 2.5, 0.125, 5.0, 0.4375, 0)
    store = humble_store()
    t = store.types
    msg = t[RANGE_T](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=12, nanosec=1), frame_id="sonar_3"
        ),
        radiation_type=0,
        field_of_view=0.4375,
        min_range=0.125,
        max_range=5.0,
        range=2.5,
    )
    path = tmp_path / "idl.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema(RANGE_T, "ros2idl", _RANGE_IDL.encode())
        cid = w.register_channel("/sonar", "cdr", sid)
        w.add_message(cid, 5, bytes(store.serialize_cdr(msg, RANGE_T)), 5)
        w.finish()
    with LogReader(path) as log:
        assert log.topics()["/sonar"].schema_encoding == "ros2idl"
        assert log.select_topic("sonar") == "/sonar"
        assert_same_value(list(log.read()), [("/sonar", reading)])


def test_occupancy_grid_round_trip(tmp_path: Path) -> None:
    from occfuse.io.log_writer import LogWriter

    values = np.array([[0, 100, -1], [50, 0, 0]], dtype=np.int8)
    path = tmp_path / "grid.mcap"
    with LogWriter(path) as w:
        w.write_occupancy_grid("/map", values, (-1.5, 2.0), 0.05, 3_000_000_000)
    with LogReader(path) as log:
        ((topic, grid),) = log.read()
    assert topic == "/map"
    assert (grid.info.width, grid.info.height) == (3, 2)
    assert grid.info.resolution == pytest.approx(0.05)
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == (-1.5, 2.0)
    assert grid.info.origin.orientation.w == 1.0
    assert grid.header.frame_id == "map" and grid.header.stamp.sec == 3
    np.testing.assert_array_equal(np.asarray(grid.data).reshape(2, 3), values)


def test_raw_image_without_step_gets_one(tmp_path: Path) -> None:
    bgr = textured_image(2, 4)
    img = Image(7, "camera", "bgr8", bgr.tobytes(), 4, 2)  # step left at 0
    got = read_all(write_with_occfuse(tmp_path / "s.mcap", [Item("/img", IMG_T, img, 7)]))
    assert got[0][1].step == 12
    np.testing.assert_array_equal(got[0][1].bgr, bgr)
