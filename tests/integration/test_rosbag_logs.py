"""ROS 1 bags and rosbag2 sqlite3 bags: the same values, topics and grids as from MCAP, and errors.

The logs are written in tmp_path with rosbags' own writers (``rosbag1.Writer``, and
``rosbag2.Writer`` with sqlite3 storage) from known values, or from a slice of
``sample_logs/normal.mcap`` converted message by message, and compared with the same content
written as MCAP by occfuse's LogWriter.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.errors import EXIT_DATA, DecodeError, LogFormatError
from occfuse.io import decode as dec
from occfuse.io.logs import LogReader
from occfuse.types import LaserScan, PoseStamped, Transform
from tests.support.bags import (
    ros1_mk,
    ros1_store,
    write_as,
    write_ros1,
    write_rosbag2,
    write_sqlite3,
)
from tests.support.logs import (
    TF_T,
    Item,
    assert_same_value,
    humble_store,
    ros_message,
    rosbags_mk,
    sample_items,
    scan_items,
    write_with_occfuse,
)

NORMAL = Path(__file__).resolve().parents[2] / "sample_logs" / "normal.mcap"
S = 1_000_000_000


def normal_slice(seconds: float = 5.0, sonar: bool = False) -> list[Item]:
    """The first seconds of normal.mcap's scans, poses and static TF (and sonar), plus a
    dynamic /tf."""
    topics = ["/scan", "/pose", "/tf_static"] + (["/sonar"] if sonar else [])
    with LogReader(NORMAL) as log:
        t0 = next(log.raw_messages()).log_time
        end = t0 + int(seconds * S)
        raws = log.raw_messages(topics, None, end)
        items = [
            Item(topic, raw.msgtype, value, raw.log_time)
            for raw, (topic, value) in zip(raws, log.read(topics, None, end), strict=True)
        ]
    for it in [it for it in items if it.topic == "/pose"]:
        p = it.value
        tr = Transform(p.stamp_ns, "map", "base_link", p.position, p.orientation, False)
        items.append(Item("/tf", TF_T, [tr], it.log_time + 1))
    return sorted(items, key=lambda it: it.log_time)


def contents(path: Path) -> tuple[dict[str, tuple[str, str | None, int]], list[tuple[str, Any]]]:
    """A log's topics (type, kind, count) and its decoded messages in order."""
    with LogReader(path) as log:
        topics = {k: (t.msgtype, t.kind, t.count) for k, t in log.topics().items()}
        return topics, list(log.read())


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cli, list(args))
    return result.exit_code, result.stdout, result.stderr


# ---------------------------------------------------------------------------------------------
# The same values as MCAP.


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3", "db3"])
def test_every_type_reads_back_as_from_mcap(tmp_path: Path, fmt: str) -> None:
    items = sample_items()
    topics, values = contents(write_as(fmt, tmp_path, items))
    want_topics, want_values = contents(write_with_occfuse(tmp_path / "ref.mcap", items))
    assert topics == want_topics
    assert [t for t, _ in values] == [it.topic for it in items]
    assert_same_value([v for _, v in values], [v for _, v in want_values])
    assert_same_value([v for _, v in values], [it.value for it in items])


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3"])
def test_normal_slice_converted_reads_as_the_mcap(tmp_path: Path, fmt: str) -> None:
    items = normal_slice()
    ref = write_with_occfuse(tmp_path / "ref.mcap", items)
    topics, values = contents(write_as(fmt, tmp_path, items))
    want_topics, want_values = contents(ref)
    assert topics == want_topics
    assert topics["/tf"][1] == topics["/tf_static"][1] == dec.TF
    assert [t for t, _ in values] == [t for t, _ in want_values]
    assert_same_value([v for _, v in values], [v for _, v in want_values])
    statics = [tr.static for t, trs in values if t in ("/tf", "/tf_static") for tr in trs]
    assert any(statics) and not all(statics)


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3"])
def test_topic_and_time_window_reads(tmp_path: Path, fmt: str) -> None:
    items = scan_items(10)
    bag = write_as(fmt, tmp_path, items)
    t0 = items[0].log_time
    with LogReader(bag) as log:
        assert log.select_topic("laser") == "/scan"
        assert log.select_topic("pose") == "/pose"
        got = [v.stamp_ns for _, v in log.read("/scan", t0 + 2 * S // 10, t0 + 5 * S // 10)]
        assert got == [it.value.stamp_ns for it in items[4:10:2]]
        assert list(log.read("/nothing")) == []
        raws = list(log.raw_messages("/pose"))
        assert [r.log_time for r in raws] == [it.log_time for it in items[1::2]]
        assert all(isinstance(v, PoseStamped) for _, v in log.read("/pose"))


def test_ros1_reader_gives_what_rosbags_reader_gives(tmp_path: Path) -> None:
    from rosbags.rosbag1 import Reader

    items = normal_slice(3.0)
    bag = write_ros1(tmp_path / "a.bag", items, compression="bz2", chunk_bytes=8192)
    t0 = items[0].log_time
    window = (t0 + S // 2, t0 + 2 * S)
    with Reader(bag) as r:
        want = [(c.topic, c.msgtype, t, bytes(d)) for c, t, d in r.messages()]
        scans = [c for c in r.connections if c.topic == "/scan"]
        want_window = [(t, bytes(d)) for _, t, d in r.messages(scans, *window)]
    with LogReader(bag) as log:
        got = [(m.topic, m.msgtype, m.log_time, m.data) for m in log.raw_messages()]
        got_window = [(m.log_time, m.data) for m in log.raw_messages("/scan", *window)]
        assert {k: t.count for k, t in log.topics().items()} == {
            k: sum(1 for w in want if w[0] == k) for k in log.topics()
        }
    assert got == want and len(got) == len(items)
    assert got_window == want_window and 0 < len(got_window) < len(want)


def test_old_tf_type_of_ros1_is_tf(tmp_path: Path) -> None:
    items = normal_slice(1.0)
    bag = write_ros1(tmp_path / "old.bag", items, tf_type="tf/msg/tfMessage")
    with LogReader(bag) as log:
        assert log.topics()["/tf_static"].msgtype == "tf/msg/tfMessage"
        assert log.topics()["/tf_static"].kind == dec.TF
        got = [v for t, v in log.read(["/tf", "/tf_static"])]
    want = [it.value for it in items if it.topic in ("/tf", "/tf_static")]
    assert_same_value(got, want)


@pytest.mark.parametrize("compression", ["bz2", "lz4"])
def test_compressed_ros1_chunks_are_read(tmp_path: Path, compression: str) -> None:
    items = scan_items(5)
    bag = write_ros1(tmp_path / f"{compression}.bag", items, compression=compression)
    _, values = contents(bag)
    assert_same_value([v for _, v in values], [it.value for it in items])


def test_sqlite3_without_stored_definitions_uses_builtin_types(tmp_path: Path) -> None:
    # rosbag2 before Iron stored no message definitions in the database
    items = scan_items(3)
    folder = write_sqlite3(tmp_path / "humble", items)
    with sqlite3.connect(folder / "humble.db3") as db:
        db.execute("DELETE FROM message_definitions")
    _, values = contents(folder)
    assert_same_value([v for _, v in values], [it.value for it in items])


def test_ros1_laserscan_decode_matches_rosbags(tmp_path: Path) -> None:
    # the normaliser on rosbags' ROS 1 objects gives the values a CDR decode gives
    items = normal_slice(1.0)
    bag = write_ros1(tmp_path / "a.bag", items)
    store = ros1_store()
    with LogReader(bag) as log:
        raws = list(log.raw_messages("/scan"))
        scans = [v for _, v in log.read("/scan")]
    for raw, scan in zip(raws, scans, strict=True):
        m = store.deserialize_ros1(raw.data, raw.msgtype)
        assert isinstance(scan, LaserScan)
        np.testing.assert_array_equal(scan.ranges, m.ranges)
        assert scan.stamp_ns == m.header.stamp.sec * S + m.header.stamp.nanosec
        assert dec.cdr_header(raw.data) == (scan.stamp_ns, "laser") and m.header.frame_id == "laser"


def test_stamp_and_frame_id_of_cdr_and_ros1_headers() -> None:
    cdr, ros1 = humble_store(), ros1_store()
    for i, frame in [(0, "laser"), (256, "l"), (1, ""), (70000, "sonar_12")]:
        items = [it for it in scan_items(1) if it.topic == "/scan"]
        scan = items[0].value
        v = LaserScan(
            scan.stamp_ns,
            frame,
            *[
                getattr(scan, f)
                for f in (
                    "angle_min",
                    "angle_increment",
                    "range_min",
                    "range_max",
                    "ranges",
                    "intensities",
                )
            ],
        )
        it = Item("/scan", items[0].msgtype, v, items[0].log_time)
        mk1 = ros1_mk(ros1)
        data1 = ros1.serialize_ros1(ros_message(mk1, it), it.msgtype)
        header_seq = i.to_bytes(4, "little")
        data1 = header_seq + bytes(data1[4:])
        data2 = cdr.serialize_cdr(ros_message(rosbags_mk(cdr), it), it.msgtype)
        assert dec.cdr_header(data1) == (scan.stamp_ns, frame)
        assert dec.cdr_header(data2) == (scan.stamp_ns, frame)


# ---------------------------------------------------------------------------------------------
# Commands.


@pytest.mark.slow
def test_build_grid_gives_the_same_grid(tmp_path: Path) -> None:
    items = normal_slice(8.0)
    grids = {}
    for fmt in ("mcap", "ros1", "sqlite3"):
        d = tmp_path / fmt
        d.mkdir()
        log = write_as(fmt, d, items)
        out = d / "g.npz"
        code, _, err = run("build-grid", str(log), "--sensor", "laser", "-o", str(out))
        assert code == 0, err
        with np.load(out, allow_pickle=False) as z:
            grids[fmt] = (z["occupancy"], z["origin"], z["resolution"])
    ref = grids["mcap"]
    assert float(np.abs(ref[0] - 0.5).max()) > 0.4  # the grid has content
    for fmt in ("ros1", "sqlite3"):
        for got, want in zip(grids[fmt], ref, strict=True):
            np.testing.assert_array_equal(got, want)


@pytest.mark.slow
def test_fuse_of_a_bag_gives_the_same_grid(tmp_path: Path) -> None:
    items = normal_slice(4.0, sonar=True)
    grids = {}
    for fmt in ("mcap", "ros1", "sqlite3"):
        d = tmp_path / fmt
        d.mkdir()
        log = write_as(fmt, d, items)
        out = d / "f.npz"
        code, _, err = run(
            "fuse",
            str(log),
            "--method",
            "two-grid-filtered",
            "--sensors",
            "sonar,laser",
            "-o",
            str(out),
        )
        assert code == 0, err
        with np.load(out, allow_pickle=False) as z:
            grids[fmt] = z["occupancy"]
    assert float(np.abs(grids["mcap"] - 0.5).max()) > 0.4  # the grid has content
    np.testing.assert_array_equal(grids["ros1"], grids["mcap"])
    np.testing.assert_array_equal(grids["sqlite3"], grids["mcap"])


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3"])
def test_info_on_bags(tmp_path: Path, fmt: str) -> None:
    items = normal_slice(2.0)
    ref = write_with_occfuse(tmp_path / "ref.mcap", items)
    bag = write_as(fmt, tmp_path, items)
    infos = []
    for log in (bag, ref):
        code, out, err = run("info", str(log), "--json")
        assert code == 0, err
        infos.append(json.loads(out))
    got, want = infos
    keys = ("topic", "type", "kind", "count", "rate_hz", "frames")
    assert [{k: t[k] for k in keys} for t in got["topics"]] == [
        {k: t[k] for k in keys} for t in want["topics"]
    ]
    assert got["static_transforms"] == want["static_transforms"]
    assert got["duration_s"] == want["duration_s"]
    assert got["message_count"] == len(items)
    assert got["profile"] == ("ros1" if fmt == "ros1" else "ros2")
    code, out, _ = run("info", str(bag))
    assert code == 0 and "/scan" in out and "/tf_static" in out


# ---------------------------------------------------------------------------------------------
# Errors: one line, exit code 1, the file named, what to do.


def one_line_error(path: Path, *phrases: str) -> str:
    code, _, err = run("info", str(path))
    assert code == EXIT_DATA, err
    assert err.strip().count("\n") == 0 and err.startswith("error: "), err
    assert str(path) in err and "Traceback" not in err
    for phrase in phrases:
        assert phrase in err, err
    return err


def _bag(tmp_path: Path, name: str = "a.bag", n: int = 20) -> Path:
    return write_ros1(tmp_path / name, scan_items(n, beams=360))


def test_ros1_v12_bag(tmp_path: Path) -> None:
    old = tmp_path / "old.bag"
    old.write_bytes(b"#ROSBAG V1.2\n" + bytes(200))
    one_line_error(old, "format V1.2 is not supported, only V2.0", "rosbag filter")


def test_unindexed_ros1_bag(tmp_path: Path) -> None:
    bag = _bag(tmp_path)
    data = bytearray(bag.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at : at + 8] = bytes(8)  # as a recorder leaves it until the bag is closed
    bag.write_bytes(bytes(data))
    one_line_error(bag, "not indexed", "rosbag reindex a.bag", "--salvage")


def test_truncated_ros1_bag(tmp_path: Path) -> None:
    bag = _bag(tmp_path)
    data = bag.read_bytes()
    bag.write_bytes(data[: len(data) // 2])
    one_line_error(
        bag, "truncated ROS 1 bag", "past the end of the file", "rosbag reindex", "--salvage"
    )


def test_ros1_bag_with_unknown_chunk_compression(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "z.bag", scan_items(5), compression="lz4")
    data = bag.read_bytes().replace(b"compression=lz4", b"compression=zst")
    bag.write_bytes(data)
    one_line_error(bag, "'zst' is not supported", "bz2 and lz4", "rosbag decompress z.bag")


def test_damaged_ros1_chunk(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "d.bag", scan_items(5), compression="lz4")
    data = bytearray(bag.read_bytes())
    at = data.index(b"compression=lz4") + 40
    data[at : at + 64] = bytes(64)
    bag.write_bytes(bytes(data))
    with pytest.raises((LogFormatError, DecodeError)) as err:
        list(LogReader(bag).read())
    assert str(bag) in str(err.value) and "\n" not in str(err.value)
    assert "--salvage" in str(err.value)


# ---------------------------------------------------------------------------------------------
# Salvage of ROS 1 bags: read record by record, without the index.


def _unindex(bag: Path) -> None:
    data = bytearray(bag.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at : at + 8] = bytes(8)
    bag.write_bytes(bytes(data))


def test_salvage_reads_an_intact_bag_as_the_index_does(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "a.bag", normal_slice(2.0), chunk_bytes=4096)
    with LogReader(bag) as log:
        want_topics = {k: (t.msgtype, t.count) for k, t in log.topics().items()}
        want = list(log.read())
    log = LogReader(bag, salvage=True)
    assert {k: (t.msgtype, t.count) for k, t in log.topics().items()} == want_topics
    got = list(log.read())
    assert [t for t, _ in got] == [t for t, _ in want]
    assert_same_value([v for _, v in got], [v for _, v in want])
    assert log.salvage_report.recovered == len(want) and not log.salvage_report.bad_chunks


def test_salvage_of_an_unindexed_bag(tmp_path: Path) -> None:
    items = scan_items(20, beams=360)
    bag = write_ros1(tmp_path / "u.bag", items, chunk_bytes=4096)
    _unindex(bag)
    log = LogReader(bag, salvage=True)
    assert log.topics()["/scan"].count == 20
    assert_same_value([v for _, v in log.read()], [it.value for it in items])
    code, out, err = run("info", str(bag), "--salvage", "--json")
    assert code == 0, err
    assert json.loads(out)["message_count"] == 40


def test_salvage_of_a_truncated_bag_reads_its_complete_chunks(tmp_path: Path) -> None:
    items = scan_items(20, beams=360)
    bag = write_ros1(tmp_path / "t.bag", items, chunk_bytes=4096)
    data = bag.read_bytes()
    bag.write_bytes(data[: len(data) // 2])
    log = LogReader(bag, salvage=True)
    got = [v for _, v in log.read()]
    assert 0 < len(got) < len(items)
    assert_same_value(got, [it.value for it in items[: len(got)]])
    report = log.salvage_report
    assert report.truncated_at == len(data) // 2 and report.recovered == len(got)
    assert "recovered" in report.summary()


def test_salvage_skips_a_damaged_chunk(tmp_path: Path) -> None:
    items = scan_items(20, beams=360)
    bag = write_ros1(tmp_path / "d.bag", items, compression="lz4", chunk_bytes=4096)
    data = bytearray(bag.read_bytes())
    at = data.index(b"compression=lz4") + 40
    data[at : at + 64] = bytes(64)
    bag.write_bytes(bytes(data))
    log = LogReader(bag, salvage=True)
    got = [v.stamp_ns for _, v in log.read()]
    want = [it.value.stamp_ns for it in items]
    assert 0 < len(got) < len(want) and set(got) <= set(want) and got == sorted(got)
    assert len(log.salvage_report.bad_chunks) == 1


def test_not_a_bag(tmp_path: Path) -> None:
    bad = tmp_path / "junk.bag"
    bad.write_text("hello\n")
    one_line_error(bad, "not a ROS 1 bag")


def test_sqlite3_file_that_is_not_a_rosbag2_database(tmp_path: Path) -> None:
    db = tmp_path / "other.db3"
    with sqlite3.connect(db) as conn:
        conn.execute("CREATE TABLE people (name TEXT)")
    one_line_error(db, "not a rosbag2 database")
    folder = write_sqlite3(tmp_path / "bag", scan_items(2))
    (folder / "bag.db3").unlink()
    with sqlite3.connect(folder / "bag.db3") as conn:
        conn.execute("CREATE TABLE people (name TEXT)")
    one_line_error(folder, "not a rosbag2 database")
    garbage = tmp_path / "garbage.db3"
    garbage.write_bytes(b"x" * 100)
    one_line_error(garbage, "not a rosbag2 sqlite3 file")


def test_sqlite3_bag_listing_a_missing_file(tmp_path: Path) -> None:
    folder = write_sqlite3(tmp_path / "bag", scan_items(2))
    (folder / "bag.db3").unlink()
    one_line_error(folder, "missing file", "bag.db3", "copy the bag's .db3 files")


@pytest.mark.parametrize(
    ("edit", "phrases"),
    [
        (
            lambda m: m.replace("  version: ", "  version: 99 #"),
            ["metadata.yaml", "version 99 is newer than the rosbags library reads", "ros2 bag"],
        ),
        (
            lambda m: "\n".join(ln for ln in m.splitlines() if not ln.startswith("  version:")),
            ["metadata.yaml", "lacks the key 'version'", "ros2 bag reindex"],
        ),
        (  # a file outside the folder that exists (rosbags looks for it inside)
            lambda m: m.replace("- bag.db3", f"- {__file__}").replace(
                "path: bag.db3", f"path: {__file__}"
            ),
            ["metadata.yaml", "lists files that are not in the bag folder", "ros2 bag reindex"],
        ),
        (lambda m: "", ["metadata.yaml", "not a rosbag2 metadata.yaml", "ros2 bag reindex"]),
        (lambda m: "a: [\n  {{{", ["metadata.yaml", "at line 2", "ros2 bag reindex"]),
    ],
    ids=["newer-version", "no-version", "absolute-path", "empty", "not-yaml"],
)
def test_bad_metadata_is_named_as_such_not_as_a_damaged_database(
    tmp_path: Path, edit: Callable[[str], str], phrases: list[str]
) -> None:
    folder = write_sqlite3(tmp_path / "bag", scan_items(2))
    meta = folder / "metadata.yaml"
    meta.write_text(edit(meta.read_text()))
    err = one_line_error(folder, *phrases)
    assert "damaged" not in err and ".recover" not in err


def test_db3_file_given_directly_is_read(tmp_path: Path) -> None:
    items = scan_items(4)
    folder = write_sqlite3(tmp_path / "bag", items)
    with LogReader(folder / "bag.db3") as log:
        assert log.files == [folder / "bag.db3"]
        assert log.topics()["/scan"].count == 4
    code, out, _ = run("info", str(folder / "bag.db3"), "--json")
    assert code == 0 and json.loads(out)["message_count"] == 8


def test_undecodable_bag_message_is_an_error_or_skipped_with_salvage(tmp_path: Path) -> None:
    folder = write_sqlite3(tmp_path / "bag", scan_items(4))
    with sqlite3.connect(folder / "bag.db3") as db:
        db.execute("UPDATE messages SET data = x'00010000ffff' WHERE id = 3")
    with pytest.raises(DecodeError, match="cannot decode message on /scan"):
        list(LogReader(folder).read())
    log = LogReader(folder, salvage=True)
    assert len(list(log.read())) == 7
    assert log.salvage_report.undecodable == 1
    assert log.salvage_report.recovered == 8


# ---------------------------------------------------------------------------------------------
# rosbag2's own zstd compression (`ros2 bag record --compression-mode file|message`).

COMPRESSED = [(s, m) for s in ("mcap", "sqlite3") for m in ("file", "message")]


@pytest.mark.parametrize(("storage", "mode"), COMPRESSED)
def test_compressed_bag_reads_as_the_uncompressed_one(
    tmp_path: Path, storage: str, mode: str
) -> None:
    items = sample_items()
    ref = write_rosbag2(tmp_path / "plain", items, storage)
    bag = write_rosbag2(tmp_path / "z", items, storage, mode)
    ext = ".mcap" if storage == "mcap" else ".db3"
    with LogReader(bag) as log:
        assert log.files == [bag / f"z{ext}{'.zstd' if mode == 'file' else ''}"]
        scans = [v for _, v in log.read(log.select_topic("laser"))]
        assert len(scans) > 0 and all(isinstance(v, LaserScan) for v in scans)
        raw = [(m.topic, m.log_time, m.data) for m in log.raw_messages()]
    with LogReader(ref) as log:
        assert raw == [(m.topic, m.log_time, m.data) for m in log.raw_messages()]
    got_topics, got = contents(bag)
    want_topics, want = contents(ref)
    assert got_topics == want_topics
    assert len(got) == len(want) == len(items)
    for (gt, gv), (wt, wv) in zip(got, want, strict=True):
        assert gt == wt
        assert_same_value(gv, wv)


def test_compressed_bag_time_window_and_topic_reads(tmp_path: Path) -> None:
    items = scan_items(10)
    bag = write_rosbag2(tmp_path / "z", items, "mcap", "file")
    t0 = items[0].log_time
    with LogReader(bag) as log:
        got = [v.stamp_ns for _, v in log.read("/pose", t0 + 250 * 1_000_000, t0 + 650 * 1_000_000)]
    assert len(got) == 4 and all(isinstance(v, int) for v in got)


@pytest.mark.slow
def test_info_and_build_grid_of_compressed_bags(tmp_path: Path) -> None:
    items = normal_slice(6.0)
    grids, infos = {}, {}
    for storage, mode in [("mcap", None), *COMPRESSED]:
        name = f"{storage}-{mode}"
        bag = write_rosbag2(tmp_path / name, items, storage, mode)
        code, out, err = run("info", str(bag), "--json")
        assert code == 0, err
        info = json.loads(out)
        infos[name] = (
            [(t["topic"], t["count"], t["rate_hz"]) for t in info["topics"]],
            info["duration_s"],
        )
        grid = tmp_path / f"{name}.npz"
        code, _, err = run("build-grid", str(bag), "--sensor", "laser", "-o", str(grid))
        assert code == 0, err
        with np.load(grid, allow_pickle=False) as z:
            grids[name] = (z["occupancy"], z["origin"], z["resolution"])
    ref = grids.pop("mcap-None")
    assert float(np.abs(ref[0] - 0.5).max()) > 0.4  # the grid has content
    for name, got in grids.items():
        assert infos[name] == infos["mcap-None"], name
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_array_equal(a, b)


def _damage_middle(path: Path) -> None:
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 16] = b"\xff" * 16
    path.write_bytes(bytes(data))


def read_error(bag: Path, named: Path, *phrases: str) -> str:
    """Reading all of ``bag`` fails with one line naming ``named``."""
    with pytest.raises(LogFormatError) as err:
        list(LogReader(bag).read())
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"{named}: "), text
    for phrase in phrases:
        assert phrase in text, text
    return text


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_damaged_compressed_file_is_a_one_line_error(tmp_path: Path, storage: str) -> None:
    bag = write_rosbag2(tmp_path / "z", scan_items(400), storage, "file")
    (zfile,) = bag.glob("*.zstd")
    _damage_middle(zfile)
    one_line_error(bag, f"error: {zfile}: ", "damaged")


def test_lone_compressed_files(tmp_path: Path) -> None:
    items = scan_items(4)
    mbag = write_rosbag2(tmp_path / "m", items, "mcap", "file")
    code, out, err = run("info", str(mbag / "m.mcap.zstd"), "--json")
    assert code == 0 and json.loads(out)["message_count"] == 8, err
    sbag = write_rosbag2(tmp_path / "s", items, "sqlite3", "file")
    one_line_error(sbag / "s.db3.zstd", "zstd-compressed file of a rosbag2 bag", "metadata.yaml")


def test_salvage_of_a_truncated_compressed_mcap_file(tmp_path: Path) -> None:
    # rosbags cuts chunks at 1 MiB: some 4 MiB, so that whole chunks precede the cut
    bag = write_rosbag2(tmp_path / "z", scan_items(1500, beams=720), "mcap", "file")
    (zfile,) = bag.glob("*.zstd")
    zfile.write_bytes(zfile.read_bytes()[: zfile.stat().st_size * 2 // 3])
    one_line_error(bag, f"error: {zfile}: ", "truncated", "--salvage")
    log = LogReader(bag, salvage=True)
    got = list(log.read())
    report = log.salvage_report
    assert 0 < len(got) == report.recovered < 3000
    assert report.truncated_at is not None and report.lost is None


def test_damaged_compressed_message_is_an_error_or_stops_with_salvage(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "z", scan_items(4), "sqlite3", "message")
    with sqlite3.connect(bag / "z.db3") as db:
        db.execute("UPDATE messages SET data = x'28b52ffdffff' WHERE id = 3")
    read_error(bag, bag / "z.db3", "damaged zstd-compressed message after 2 messages")
    log = LogReader(bag, salvage=True)
    assert len(list(log.read())) == 2
    assert (log.salvage_report.recovered, log.salvage_report.lost) == (2, 6)


def test_damaged_compressed_mcap_message(tmp_path: Path) -> None:
    from occfuse.io.rosbag2_zstd import decompress_message

    with pytest.raises(ValueError, match="damaged zstd-compressed message"):
        decompress_message(b"\x28\xb5\x2f\xfd\xff\xff")
    bag = write_rosbag2(tmp_path / "z", scan_items(4), "mcap", "message")
    (mfile,) = bag.glob("*.mcap")
    data = bytearray(mfile.read_bytes())
    frame = data.index(b"\x28\xb5\x2f\xfd", data.index(b"\x28\xb5\x2f\xfd") + 4)
    data[frame + 4 : frame + 12] = b"\xff" * 8
    mfile.write_bytes(bytes(data))
    read_error(bag, mfile, "damaged zstd-compressed message", "--salvage")
    log = LogReader(bag, salvage=True)
    assert len(list(log.read())) == 7
    assert log.salvage_report.undecodable == 1


def test_build_grid_of_a_cut_ros1_bag_with_salvage_reports_it_once(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "whole.bag", normal_slice(3.0), chunk_bytes=4096)
    data = bag.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) * 3 // 4])
    grid = tmp_path / "g.npz"
    code, _, err = run("build-grid", str(cut), "--sensor", "laser", "-o", str(grid), "--salvage")
    assert code == 0, err
    lines = err.splitlines()
    assert sum("truncated" in ln for ln in lines if ln.startswith("warning:")) == 1, err
    (report,) = [ln for ln in lines if ln.startswith("salvage: ")]
    assert "recovered" in report and "truncated" in report
    # cut before the first message: nothing to build from is a data error, not "no pose topic"
    (tmp_path / "stub.bag").write_bytes(data[:200])
    code, _, err = run(
        "build-grid", str(tmp_path / "stub.bag"), "--sensor", "laser", "-o", str(grid),
        "--salvage", "--overwrite",
    )  # fmt: skip
    assert code == EXIT_DATA, err
    assert "the log holds no message; salvage: recovered 0 messages" in err.splitlines()[-1]
