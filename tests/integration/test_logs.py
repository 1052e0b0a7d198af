"""LogReader: damaged files, topic selection, time windows and order, memory, rosbag2 folders."""

from __future__ import annotations

import logging
import random
import re
import struct
import tracemalloc
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from occfuse.errors import (
    EXIT_USAGE,
    LogFormatError,
    OccfuseError,
    TopicNotFoundError,
    UsageError,
)
from occfuse.io.logs import LogReader
from occfuse.types import Image, PoseStamped
from tests.support.logs import (
    CIMG_T,
    MS,
    POSE_T,
    SCAN_T,
    T0,
    Item,
    assert_same_value,
    humble_store,
    ros_message,
    rosbags_mk,
    scan_items,
    scan_value,
    write_with_occfuse,
    write_with_rosbags,
    yaw_q,
)


@pytest.fixture(autouse=True)
def _quiet_salvage_warnings(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.ERROR, logger="occfuse.io.mcap_container")


class ChunkInfo(NamedTuple):
    start: int
    length: int
    messages: int


def chunk_layout(path: Path) -> list[ChunkInfo]:
    """The chunks of ``path`` in file order, read with mcap's own reader."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        f.seek(0)
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    indexes = sorted(summary.chunk_indexes, key=lambda ci: ci.chunk_start_offset)
    assert len(indexes) == len(chunks)
    return [
        ChunkInfo(
            ci.chunk_start_offset,
            ci.chunk_length,
            sum(isinstance(r, Message) for r in breakup_chunk(ch)),
        )
        for ci, ch in zip(indexes, chunks, strict=True)
    ]


def summary_start(path: Path) -> int:
    """The footer's summary start offset."""
    data = path.read_bytes()
    op, _length, start, _offsets, _crc = struct.unpack("<BQQQI", data[-8 - 29 : -8])
    assert op == 0x02
    return start


def raw(path: Path, salvage: bool = False) -> list[tuple[str, int, bytes]]:
    with LogReader(path, salvage=salvage) as log:
        return [(m.topic, m.log_time, m.data) for m in log.raw_messages()]


def assert_names_file_offset_and_salvage(err: LogFormatError, path: Path) -> str:
    msg = str(err)
    assert msg.startswith(f"{path}: "), msg
    assert re.search(r"byte \d+", msg), msg
    assert "--salvage" in msg, msg
    assert "\n" not in msg
    return msg


# ---------------------------------------------------------------------------------------------
# Truncation.


def test_chunked_log_has_several_chunks(chunked_log: Path) -> None:
    chunks = chunk_layout(chunked_log)
    assert len(chunks) >= 10
    assert sum(c.messages for c in chunks) == 240


CUTS = {  # name -> function of (chunks, summary start, file size) giving the cut offset
    "inside chunk 0": lambda ch, s, n: ch[0].start + ch[0].length // 2,
    "inside chunk 3": lambda ch, s, n: ch[3].start + 20,
    "inside the last chunk": lambda ch, s, n: ch[-1].start + ch[-1].length - 1,
    "after chunk 4's message index": lambda ch, s, n: ch[5].start,
    "inside the summary": lambda ch, s, n: s + 10,
    "inside the footer": lambda ch, s, n: n - 20,
    "inside the closing magic": lambda ch, s, n: n - 3,
}


def _cut(chunked_log: Path, tmp_path: Path, where: str) -> tuple[Path, int, list[ChunkInfo]]:
    data = chunked_log.read_bytes()
    chunks = chunk_layout(chunked_log)
    cut = CUTS[where](chunks, summary_start(chunked_log), len(data))
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[:cut])
    return path, cut, chunks


@pytest.mark.parametrize("where", list(CUTS))
def test_truncated_file_raises_naming_file_offset_and_salvage(
    chunked_log: Path, tmp_path: Path, where: str
) -> None:
    path, cut, chunks = _cut(chunked_log, tmp_path, where)
    with pytest.raises(LogFormatError) as err, LogReader(path) as log:
        list(log.read())
    msg = assert_names_file_offset_and_salvage(err.value, path)
    assert "truncated" in msg
    assert f"byte {cut}" in msg  # where the file ends
    cut_chunk = [c for c in chunks if c.start < cut < c.start + c.length]
    if cut_chunk:  # and the record it cuts
        assert f"record at byte {cut_chunk[0].start} " in msg


@pytest.mark.parametrize("where", list(CUTS))
def test_salvage_recovers_the_readable_prefix_of_a_truncated_file(
    chunked_log: Path, tmp_path: Path, where: str
) -> None:
    path, cut, chunks = _cut(chunked_log, tmp_path, where)
    intact = raw(chunked_log)
    n = sum(c.messages for c in chunks if c.start + c.length <= cut)
    with LogReader(path, salvage=True) as log:
        got = [(m.topic, m.log_time, m.data) for m in log.raw_messages()]
        report = log.salvage_report
    assert got == intact[:n]
    assert report.recovered == n
    assert report.truncated_at == cut
    assert report.lost is None  # the statistics were in the lost summary
    assert report.summary().startswith(f"recovered {n} messages, lost an unknown number")
    assert f"file truncated at byte {cut}" in report.summary()


def test_salvaged_prefix_decodes_to_the_intact_values(chunked_log: Path, tmp_path: Path) -> None:
    path, _cut_at, _ = _cut(chunked_log, tmp_path, "inside chunk 3")
    with LogReader(chunked_log) as log:
        intact = list(log.read())
    with LogReader(path, salvage=True) as log:
        got = list(log.read())
        assert log.topics()["/scan"].count == -1  # no statistics to tell
    assert 0 < len(got) < len(intact)
    for (t1, v1), (t2, v2) in zip(got, intact[: len(got)], strict=True):
        assert t1 == t2
        assert_same_value(v1, v2)


# ---------------------------------------------------------------------------------------------
# Damaged bytes.


def _flip_in_chunk(chunked_log: Path, tmp_path: Path, k: int) -> tuple[Path, ChunkInfo]:
    data = bytearray(chunked_log.read_bytes())
    chunk = chunk_layout(chunked_log)[k]
    data[chunk.start + chunk.length - 40] ^= 0xFF  # inside the compressed data
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    return path, chunk


def test_byte_flip_in_a_chunk_raises_naming_the_chunk_offset(
    chunked_log: Path, tmp_path: Path
) -> None:
    path, chunk = _flip_in_chunk(chunked_log, tmp_path, 2)
    with LogReader(path) as log, pytest.raises(LogFormatError) as err:
        list(log.read())
    msg = assert_names_file_offset_and_salvage(err.value, path)
    assert f"damaged chunk at byte {chunk.start}:" in msg


def test_salvage_skips_a_damaged_chunk_and_counts_what_is_lost(
    chunked_log: Path, tmp_path: Path
) -> None:
    path, chunk = _flip_in_chunk(chunked_log, tmp_path, 2)
    chunks = chunk_layout(chunked_log)
    before = sum(c.messages for c in chunks[:2])
    intact = raw(chunked_log)
    with LogReader(path, salvage=True) as log:
        got = [(m.topic, m.log_time, m.data) for m in log.raw_messages()]
        report = log.salvage_report
    assert got == intact[:before] + intact[before + chunk.messages :]
    assert report.recovered == len(intact) - chunk.messages
    assert report.expected == len(intact)
    assert report.lost == chunk.messages
    assert [offset for offset, _ in report.bad_chunks] == [chunk.start]
    assert report.truncated_at is None
    assert report.summary() == (
        f"recovered {len(got)} messages, lost {chunk.messages}; skipped 1 damaged chunk(s)"
    )


def test_damaged_summary_is_caught_by_its_crc(chunked_log: Path, tmp_path: Path) -> None:
    data = bytearray(chunked_log.read_bytes())
    data[len(data) - 8 - 29 - 30] ^= 0x01  # inside the last summary record before the footer
    path = tmp_path / "summary.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(LogFormatError, match="CRC") as err:
        LogReader(path)
    assert_names_file_offset_and_salvage(err.value, path)
    assert raw(path, salvage=True) == raw(chunked_log)  # the data section is intact


def test_unprotected_summary_damage_is_a_log_format_error(tmp_path: Path) -> None:
    """rosbags writes no summary CRC: a channel id damaged there must not escape as KeyError."""
    bag = write_with_rosbags(tmp_path / "bag", scan_items(3))
    path = bag / "bag.mcap"
    data = bytearray(path.read_bytes())
    offset = summary_start(path)
    while data[offset] != 0x04:  # the first Channel record of the summary
        offset += 9 + int.from_bytes(data[offset + 1 : offset + 9], "little")
    data[offset + 9 : offset + 11] = (99).to_bytes(2, "little")
    path.write_bytes(bytes(data))
    with LogReader(path) as log, pytest.raises(LogFormatError, match="unknown channel id"):
        list(log.read())
    with LogReader(path, salvage=True) as log:  # the chunks repeat the channel records
        assert len(list(log.read("/scan"))) == 3


@pytest.mark.parametrize(
    "content",
    [b"", b"hello, world\n" * 10, b"\x89PNG\r\n\x1a\n" + bytes(100), b"\x89MCAP0\r"],
    ids=["empty", "text", "png", "short-magic"],
)
@pytest.mark.parametrize("salvage", [False, True])
def test_not_an_mcap_file(tmp_path: Path, content: bytes, salvage: bool) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    with pytest.raises(LogFormatError, match="not an MCAP file") as err:
        LogReader(path, salvage=salvage)
    assert str(path) in str(err.value) and "magic" in str(err.value)


def test_damage_anywhere_raises_only_log_format_error(chunked_log: Path, tmp_path: Path) -> None:
    """Cut at, or flip a byte at, many places: the only exception is LogFormatError."""
    data = chunked_log.read_bytes()
    rng = random.Random(7)
    path = tmp_path / "damaged.mcap"
    cases = [data[:cut] for cut in range(0, len(data), 307)]
    for pos in rng.sample(range(8, len(data)), 100):
        flipped = bytearray(data)
        flipped[pos] ^= 1 << rng.randrange(8)
        cases.append(bytes(flipped))
    for content in cases:
        path.write_bytes(content)
        for salvage in (False, True):
            try:
                with LogReader(path, salvage=salvage) as log:
                    log.topics()
                    list(log.raw_messages())  # chunk CRCs keep damage from the decoders
            except LogFormatError:
                pass


# ---------------------------------------------------------------------------------------------
# Topics.


@pytest.fixture
def two_laser_log(tmp_path: Path) -> Path:
    items = scan_items(2)
    items += [
        Item("/front_scan", SCAN_T, scan_value(0, T0 + 5), T0 + 5),
        Item(
            "/camera/image/compressed",
            CIMG_T,
            Image(T0 + 6, "camera", "jpeg", b"\xff\xd8\xff"),
            T0 + 6,
        ),
    ]
    return write_with_occfuse(tmp_path / "two.mcap", items)


def test_select_topic_prefers_the_default_name(two_laser_log: Path) -> None:
    with LogReader(two_laser_log) as log:
        assert log.select_topic("laser") == "/scan"
        assert log.select_topic("laser", "/front_scan") == "/front_scan"
        assert log.select_topic("pose") == "/pose"


def test_select_topic_takes_the_first_of_the_kind_without_a_default(tmp_path: Path) -> None:
    items = [
        Item("/b_scan", SCAN_T, scan_value(0, 10), 10),
        Item("/a_scan", SCAN_T, scan_value(0, 11), 11),
    ]
    with LogReader(write_with_occfuse(tmp_path / "x.mcap", items)) as log:
        assert log.select_topic("laser") == "/a_scan"


def test_select_topic_leaves_goals_and_depth_images_unless_named(tmp_path: Path) -> None:
    """A goal is no robot pose and a depth image no colour image, even when they sort first
    (RealSense's aligned_depth_to_color before color); named, they are taken."""
    jpeg = b"\xff\xd8\xff"
    items = [
        Item(
            "/camera/aligned_depth_to_color/image_raw/compressedDepth",
            CIMG_T,
            Image(10, "camera", "png", jpeg),
            10,
        ),
        Item("/camera/color/image_raw/compressed", CIMG_T, Image(11, "camera", "jpeg", jpeg), 11),
        Item(
            "/goal_pose", POSE_T, PoseStamped(12, "map", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)), 12
        ),
        Item(
            "/robot_pose", POSE_T, PoseStamped(13, "map", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)), 13
        ),
    ]
    with LogReader(write_with_occfuse(tmp_path / "x.mcap", items)) as log:
        assert log.select_topic("image") == "/camera/color/image_raw/compressed"
        assert log.select_topic("pose") == "/robot_pose"
        assert log.select_topic("pose", "/goal_pose") == "/goal_pose"
    with LogReader(write_with_occfuse(tmp_path / "y.mcap", items[:1] + items[2:3])) as log:
        assert log.select_topic("image").endswith("compressedDepth")  # the only one
        assert log.select_topic("pose") == "/goal_pose"


def test_unknown_topic_lists_the_topics_of_that_kind(two_laser_log: Path) -> None:
    with LogReader(two_laser_log) as log, pytest.raises(TopicNotFoundError) as err:
        log.select_topic("laser", "/nope")
    msg = str(err.value)
    assert msg == (
        f"{two_laser_log}: topic /nope not found (laser topics in the log: /front_scan, /scan)"
    )
    assert err.value.exit_code == EXIT_USAGE


def test_topic_of_the_wrong_kind(two_laser_log: Path) -> None:
    with LogReader(two_laser_log) as log, pytest.raises(TopicNotFoundError) as err:
        log.select_topic("laser", "/pose")
    msg = str(err.value)
    assert "/pose has type geometry_msgs/msg/PoseStamped, not a laser type" in msg
    assert "laser topics in the log: /front_scan, /scan" in msg


def test_log_without_the_kind(tmp_path: Path) -> None:
    items = [it for it in scan_items(3) if it.topic == "/pose"]
    path = write_with_occfuse(tmp_path / "poses.mcap", items)
    with LogReader(path) as log:
        with pytest.raises(TopicNotFoundError) as err:
            log.select_topic("laser")
        assert "no laser topic in the log (topics present: /pose)" in str(err.value)
        with pytest.raises(TopicNotFoundError, match="the log has no laser topic"):
            log.select_topic("laser", "/scan")


# ---------------------------------------------------------------------------------------------
# Time windows, filtering and order.


def test_time_window_is_start_inclusive_end_exclusive_across_chunks(chunked_log: Path) -> None:
    start, end = T0 + 17 * 100 * MS, T0 + 83 * 100 * MS  # scan 17 .. scan 82
    with LogReader(chunked_log) as log:
        got = list(log.read("/scan", start_ns=start, end_ns=end))
        assert [v.stamp_ns for _, v in got] == [T0 + i * 100 * MS for i in range(17, 83)]
        assert {t for t, _ in got} == {"/scan"}
        for _, v in got:  # each value is the scan written at that time
            i = (v.stamp_ns - T0) // (100 * MS)
            assert_same_value(v, scan_value(i, v.stamp_ns, 32))
        both = list(log.raw_messages(["/scan", "/pose"], start, end))
        assert len(both) == 2 * 66
        assert [m.log_time for m in log.raw_messages(None, end - 1, end + 2)] == [end, end + 1]
        assert list(log.read("/scan", start_ns=end, end_ns=end)) == []
        assert len(list(log.read(start_ns=T0 + 119 * 100 * MS))) == 2  # the last scan and pose


def test_topic_filter(chunked_log: Path) -> None:
    with LogReader(chunked_log) as log:
        poses = list(log.read(["/pose"]))
        assert len(poses) == 120 and all(isinstance(v, PoseStamped) for _, v in poses)
        assert list(log.read("/nope")) == []
        assert len(list(log.read())) == 240


def test_interleaved_topics_come_in_log_time_order(chunked_log: Path) -> None:
    msgs = raw(chunked_log)
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)
    assert [topic for topic, _, _ in msgs[:4]] == ["/scan", "/pose", "/scan", "/pose"]


def test_chunks_written_out_of_time_order_are_merged_in_log_time_order(tmp_path: Path) -> None:
    # three batches: late times first, then early ones, then times overlapping both, shuffled
    rng = random.Random(3)
    late = list(range(100, 160))
    early = list(range(0, 60))
    mixed = list(range(60, 100)) + [i + 0.5 for i in range(0, 160, 7)]
    rng.shuffle(mixed)
    order = late + early + mixed
    items = [
        Item(
            "/pose",
            POSE_T,
            PoseStamped(int(t * 2 * MS), "map", (float(t), 0.0, 0.0), yaw_q(0.0)),
            int(t * 2 * MS),
        )
        for t in order
    ]
    path = write_with_occfuse(tmp_path / "ooo.mcap", items, chunk_size=1024)
    chunks = chunk_layout(path)
    assert len(chunks) >= 8
    with LogReader(path) as log:
        got = [v for _, v in log.read("/pose")]
    assert [v.stamp_ns for v in got] == sorted(it.log_time for it in items)
    assert [v.position[0] for v in got] == sorted(float(t) for t in order)
    window = [v.position[0] for _, v in LogReader(path).read("/pose", 40 * MS, 120 * MS)]
    assert window == sorted(float(t) for t in order if 20 <= t < 60)


def test_streaming_memory_stays_near_one_chunk(tmp_path: Path) -> None:
    """A ~20 MB log is read with a peak heap far below its decompressed size."""
    from occfuse.io.log_writer import LogWriter

    path = tmp_path / "big.mcap"
    payload = np.tile(np.arange(256, dtype=np.uint8), 400)  # 100 KiB, compresses well
    n = 200
    with LogWriter(path) as w:  # default 1 MiB chunks: about 20 of them
        for i in range(n):
            msg = w.msg(CIMG_T, header=w.header(i * MS, "camera"), format="jpeg", data=payload)
            w.write("/camera/image/compressed", CIMG_T, msg, i * MS)
    total = n * payload.size
    assert path.stat().st_size < total / 10  # the file is small; what it holds is not
    with LogReader(path) as log:
        tracemalloc.start()
        try:
            seen = 0
            for m in log.raw_messages():
                seen += len(m.data)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert seen >= total  # payloads plus their CDR headers
    assert peak < total / 5, f"peak {peak / 1e6:.1f} MB for a {total / 1e6:.1f} MB log"


# ---------------------------------------------------------------------------------------------
# Unindexed files.


def _plain_writer_log(path: Path, **writer_options: object) -> Path:
    """Five poses written by mcap's writer with ``writer_options`` (no chunks, no summary)."""
    from mcap.writer import Writer

    store = humble_store()
    text, _ = store.generate_msgdef(POSE_T, ros_version=2)
    with path.open("wb") as f:
        w = Writer(f, **writer_options)  # type: ignore[arg-type]
        w.start(profile="ros2", library="test")
        sid = w.register_schema(POSE_T, "ros2msg", text.encode())
        cid = w.register_channel("/pose", "cdr", sid)
        for i in range(5):
            p = PoseStamped(1000 + i, "map", (float(i), 0.0, 0.0), yaw_q(0.0))
            msg = ros_message(rosbags_mk(store), Item("/pose", POSE_T, p, p.stamp_ns))
            w.add_message(cid, p.stamp_ns, bytes(store.serialize_cdr(msg, POSE_T)), p.stamp_ns)
        w.finish()
    return path


@pytest.mark.parametrize(
    "options",
    [
        {"use_chunking": False},
        {
            "use_chunking": False,
            "use_statistics": False,
            "repeat_channels": False,
            "repeat_schemas": False,
            "use_summary_offsets": False,
        },
    ],
    ids=["unchunked", "no-summary"],
)
def test_unindexed_files_are_read_linearly(tmp_path: Path, options: dict[str, object]) -> None:
    from mcap.writer import IndexType

    path = _plain_writer_log(tmp_path / "plain.mcap", index_types=IndexType.NONE, **options)
    with LogReader(path) as log:
        got = [v.position[0] for _, v in log.read("/pose", start_ns=1001)]
        assert got == [1.0, 2.0, 3.0, 4.0]
        assert log.topics()["/pose"].kind == "pose"


# ---------------------------------------------------------------------------------------------
# rosbag2 folders.


def test_rosbag2_folder_is_accepted_wherever_a_file_is(tmp_path: Path) -> None:
    bag = write_with_rosbags(tmp_path / "bag", scan_items(5))
    with LogReader(bag) as log:
        assert log.files == [bag / "bag.mcap"]
        assert log.topics()["/scan"].count == 5
        assert [v.stamp_ns for _, v in log.read(log.select_topic("laser"))] == [
            T0 + i * 100 * MS for i in range(5)
        ]
    assert raw(bag) == raw(bag / "bag.mcap")


def test_rosbag2_folder_with_split_files_reads_them_all(tmp_path: Path) -> None:
    bag = tmp_path / "split"
    bag.mkdir()
    items = scan_items(6)
    write_with_occfuse(bag / "split_0.mcap", items[:6])
    write_with_occfuse(bag / "split_1.mcap", items[6:])
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
        "  relative_file_paths:\n  - split_0.mcap\n  - split_1.mcap\n"
    )
    with LogReader(bag) as log:
        assert log.files == [bag / "split_0.mcap", bag / "split_1.mcap"]
        assert log.topics()["/scan"].count == 6
        assert [v.stamp_ns for _, v in log.read("/scan")] == [
            it.log_time for it in items if it.topic == "/scan"
        ]


def test_rosbag2_sqlite3_bag_is_read(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = humble_store()
    bag = tmp_path / "sqlbag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/pose", POSE_T, typestore=store)
        msg = store.types[POSE_T](
            header=store.types["std_msgs/msg/Header"](
                stamp=store.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="map"
            ),
            pose=store.types["geometry_msgs/msg/Pose"](
                position=store.types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                orientation=store.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        )
        w.write(conn, 1, store.serialize_cdr(msg, POSE_T))
    with LogReader(bag) as log:  # more in tests/integration/test_rosbag_logs.py
        assert log.files == [bag / "sqlbag.db3"]
        assert [v.stamp_ns for _, v in log.read(log.select_topic("pose"))] == [1_000_000_000]


@pytest.mark.parametrize("mode", ["file", "message"])
def test_rosbag2_compression_other_than_zstd_is_a_clear_error(tmp_path: Path, mode: str) -> None:
    # zstd-compressed bags are read (tests/integration/test_rosbag_logs.py); other formats not
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    store = humble_store()
    bag = tmp_path / "zbag"
    w = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    w.set_compression(CompressionMode[mode.upper()], CompressionFormat.ZSTD)
    with w:
        conn = w.add_connection("/x", "std_msgs/msg/String", typestore=store)
        data = store.serialize_cdr(
            store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"
        )
        w.write(conn, 1, data)
    meta = bag / "metadata.yaml"
    meta.write_text(meta.read_text().replace("compression_format: zstd", "compression_format: lz4"))
    with pytest.raises(
        LogFormatError, match=f"rosbag2 {mode}-compressed bag in format 'lz4'"
    ) as err:
        LogReader(bag)
    text = str(err.value)
    assert text.startswith(f"{bag}: ") and "\n" not in text
    assert "ros2 bag decompress" in text and "ros2 bag convert" in text


def test_rosbag2_folder_problems(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(LogFormatError, match=r"no metadata\.yaml"):
        LogReader(empty)
    missing = tmp_path / "missing"
    missing.mkdir()
    (missing / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  storage_identifier: mcap\n"
        "  relative_file_paths: [gone.mcap]\n"
    )
    with pytest.raises(LogFormatError, match=r"gone\.mcap"):
        LogReader(missing)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    with pytest.raises(LogFormatError, match=r"unreadable metadata\.yaml"):
        LogReader(broken)
    with pytest.raises(UsageError, match="no such file") as err:
        LogReader(tmp_path / "nowhere.mcap")
    assert isinstance(err.value, OccfuseError)


# ---------------------------------------------------------------------------------------------
# LogWriter's file handling.


def test_log_writer_leaves_nothing_behind_on_error(tmp_path: Path) -> None:
    from occfuse.io.log_writer import LogWriter

    path = tmp_path / "out.mcap"
    with pytest.raises(RuntimeError), LogWriter(path) as w:
        w.write_scan("/scan", scan_value(0, 1))
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_log_writer_does_not_replace_a_file_without_overwrite(tmp_path: Path) -> None:
    from occfuse.errors import OutputExistsError
    from occfuse.io.log_writer import LogWriter

    path = write_with_occfuse(tmp_path / "out.mcap", scan_items(1))
    before = path.read_bytes()
    with pytest.raises(OutputExistsError), LogWriter(path) as w:
        w.write_scan("/scan", scan_value(0, 1))
    assert path.read_bytes() == before
    with LogWriter(path, overwrite=True) as w:
        w.write_scan("/scan", scan_value(5, 99))
    assert [v.stamp_ns for _, v in LogReader(path).read()] == [99]


def test_chunk_parsing_gives_the_records_of_the_mcap_library() -> None:
    """occfuse's struct-based chunk parser against mcap's own, on every chunk of a sample log."""
    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk, get_chunk_data_stream

    from occfuse.io.mcap_container import _parse_chunk

    path = Path(__file__).resolve().parents[2] / "sample_logs" / "doorway.mcap"
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None and summary.chunk_indexes
        n_messages = 0
        for ci in summary.chunk_indexes:
            f.seek(ci.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            stream, size = get_chunk_data_stream(chunk, validate_crc=True)
            data = stream.read(size)
            theirs = breakup_chunk(chunk, validate_crc=True)
            assert _parse_chunk(data, None) == theirs
            n_messages += sum(isinstance(r, Message) for r in theirs)
            some = {next(iter(ci.message_index_offsets))}
            assert _parse_chunk(data, some) == [
                r for r in theirs if not isinstance(r, Message) or r.channel_id in some
            ]
            with pytest.raises(ValueError, match="runs past the chunk's end"):
                _parse_chunk(data[:-3], None)
    assert n_messages > 1000
