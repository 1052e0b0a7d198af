"""Fuzzing the readers of user files: MCAP logs, CARMEN text logs and YAML configs.

The only acceptable outcomes are success or an :class:`~occfuse.errors.OccfuseError` with a
one-line message: no other exception, no hang, no partial output file. From the command line:
exit code 0, 1 or 2, stderr exactly one ``error: ...`` line without a traceback, and, when the
exit code is not 0, neither the output nor a temporary file left in the folder.

Hypothesis draws the damage (truncations, bit flips, overwritten bytes, overwritten chunk
regions), the CARMEN lines and the YAML documents; the example counts are small enough that
the module runs in well under 40 s on two cores. Every example runs under a time limit, so a
hang fails the test instead of stalling the suite. The deterministic tests after each fuzz test
pin the bugs it found.
"""

from __future__ import annotations

import bz2
import contextlib
import copy
import gzip
import math
import signal
import sys
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from occfuse.cli.main import cli
from occfuse.config import MAX_CONFIG_BYTES, load_yaml, parse_section
from occfuse.errors import OccfuseError
from occfuse.io.log_writer import LogWriter
from occfuse.io.logs import LogReader
from occfuse.pipeline.config import load_pipeline
from occfuse.sim.world import load_world
from occfuse.stages.build_config import BuildConfig
from occfuse.stages.import_carmen import import_carmen_to_files as import_carmen
from occfuse.types import CameraInfo, Image, LaserScan, PoseStamped, RangeReading, Transform
from tests.support.logs import (
    MS,
    T0,
    jpeg_bytes,
    ros_message,
    rosbags_mk,
    sample_items,
    textured_image,
)

ROOT = Path(__file__).resolve().parents[2]

#: Settings of every fuzz test: few examples, a deadline that only a hang or a blow-up misses.
FUZZ = {
    "deadline": 5000,
    "database": None,
    "suppress_health_check": [HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
}


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Fail instead of hanging: SIGALRM after ``seconds`` (POSIX; no limit elsewhere)."""
    if sys.platform == "win32":
        yield
        return

    def hang(signum: int, frame: Any) -> None:
        raise AssertionError(f"no result after {seconds} s: a hang")

    previous = signal.signal(signal.SIGALRM, hang)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def scratch() -> Iterator[Path]:
    """A fresh folder per hypothesis example (``tmp_path`` is shared by all examples)."""
    with tempfile.TemporaryDirectory() as name:
        yield Path(name)


def temporaries(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob("*") if ".tmp" in p.name]


def assert_one_line(err: OccfuseError) -> None:
    text = str(err)
    assert text and "\n" not in text and "\r" not in text, repr(text)


def run_cli(*args: str | Path, outputs: tuple[Path, ...] = ()) -> int:
    """Invoke the CLI (``-q``: errors only); check the outcome rules; return the exit code."""
    result = CliRunner().invoke(cli, ["-q", *map(str, args)])
    err = result.stderr
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    assert result.exit_code in (0, 1, 2), (result.exit_code, err)
    assert "Traceback" not in err, err
    if result.exit_code:
        assert len(err.splitlines()) == 1 and err.startswith("error: "), err
        assert "internal error" not in err, err
        for out in outputs:
            assert not out.exists(), f"{out.name} left after exit code {result.exit_code}"
    return result.exit_code


# ---------------------------------------------------------------------------------------------
# MCAP: a small real log, damaged.


def write_small_log(path: Path) -> Path:
    """Scans, sonar ranges, poses, JPEG images, camera info and tf_static in ~30 small chunks."""
    jpeg = jpeg_bytes(textured_image(24, 32), quality=80)
    k = np.array([[20.0, 0, 16.0], [0, 20.0, 12.0], [0, 0, 1]])
    with LogWriter(path, chunk_size=1024) as w:
        w.write_transforms(
            "/tf_static",
            [
                Transform(T0, "base_link", frame, (x, y, 0.2), (0.0, 0.0, 0.0, 1.0), True)
                for frame, x, y in (
                    ("laser", 0.1, 0.0),
                    ("sonar_0", 0.2, 0.0),
                    ("sonar_1", 0.0, 0.2),
                    ("camera", 0.1, 0.0),
                )
            ],
            T0,
        )
        w.write_camera_info(
            "/camera/camera_info", CameraInfo(T0, "camera", 32, 24, "plumb_bob", np.zeros(5), k)
        )
        for i in range(40):
            t = T0 + i * 100 * MS
            w.write_pose("/pose", PoseStamped(t, "map", (0.05 * i, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
            ranges = np.linspace(1.0, 3.0, 16, dtype=np.float32)
            ranges[3] = np.inf
            w.write_scan("/scan", LaserScan(t + 1, "laser", -1.5, 0.2, 0.1, 8.0, ranges))
            for k_ in range(2):
                w.write_range(
                    "/sonar", RangeReading(t + 2, f"sonar_{k_}", 1.0 + 0.1 * k_, 0.47, 0.15, 5.0, 0)
                )
            if i % 8 == 0:
                w.write_image("/camera/image/compressed", Image(t + 3, "camera", "jpeg", jpeg))
    return path


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, list[tuple[int, int]]]:
    """The log's bytes and its chunks as (offset, length)."""
    path = write_small_log(tmp_path_factory.mktemp("log") / "small.mcap")
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = [(ci.chunk_start_offset, ci.chunk_length) for ci in summary.chunk_indexes]
    assert len(chunks) >= 5
    read_everything(path, salvage=False)  # intact, it reads; and the decoders are warm
    return path.read_bytes(), chunks


def read_everything(path: Path, salvage: bool) -> None:
    """The whole reading path: topics, every message decoded, every image to BGR."""
    reader = LogReader(path, salvage=salvage)
    reader.topics()
    for _topic, value in reader.read():
        if isinstance(value, Image):
            assert value.bgr.ndim == 3
    reader.salvage_report.summary()


@st.composite
def damage(draw: st.DrawFn, data: bytes, chunks: list[tuple[int, int]]) -> bytes:
    """``data`` truncated, with bits flipped, with bytes or a chunk's bytes overwritten."""
    out = bytearray(data)
    kind = draw(st.sampled_from(["truncate", "flip", "overwrite", "chunk", "chunk+truncate"]))
    if kind == "flip":
        for offset, bit in draw(
            st.lists(
                st.tuples(st.integers(0, len(out) - 1), st.integers(0, 7)), min_size=1, max_size=4
            )
        ):
            out[offset] ^= 1 << bit
    elif kind == "overwrite":
        offset = draw(st.integers(0, len(out) - 1))
        junk = draw(st.binary(min_size=1, max_size=64))[: len(out) - offset]
        out[offset : offset + len(junk)] = junk
    elif kind.startswith("chunk"):
        start, length = draw(st.sampled_from(chunks))
        offset = draw(st.integers(start, start + length - 1))
        junk = draw(st.binary(min_size=1, max_size=length))[: start + length - offset]
        out[offset : offset + len(junk)] = junk
    if kind.endswith("truncate"):
        out = out[: draw(st.integers(0, len(out) - 1))]
    return bytes(out)


@settings(max_examples=80, **FUZZ)
@given(data=st.data())
@pytest.mark.slow
def test_damaged_log_reads_or_raises_one_line(small_log: Any, data: st.DataObject) -> None:
    raw = data.draw(damage(*small_log))
    with scratch() as folder, time_limit(20):
        path = folder / "damaged.mcap"
        path.write_bytes(raw)
        for salvage in (False, True):
            try:
                read_everything(path, salvage)
            except OccfuseError as err:
                assert_one_line(err)


@settings(max_examples=50, **FUZZ)
@given(data=st.data(), salvage=st.booleans())
@pytest.mark.slow
def test_damaged_log_on_the_command_line(
    small_log: Any, data: st.DataObject, salvage: bool
) -> None:
    raw = data.draw(damage(*small_log))
    flag = ["--salvage"] if salvage else []
    with scratch() as folder, time_limit(30):
        log, out = folder / "damaged.mcap", folder / "grid.npz"
        log.write_bytes(raw)
        run_cli("info", log, *flag)
        run_cli("info", log, "--json", *flag)
        run_cli(
            "build-grid",
            log,
            "--sensor",
            "laser",
            "--resolution",
            "0.1",
            "-o",
            out,
            "--png",
            folder / "grid.png",
            *flag,
            outputs=(out, folder / "grid.png", folder / "grid.yaml"),
        )
        assert temporaries(folder) == []


def test_every_truncation_point_of_one_record(small_log: Any, tmp_path: Path) -> None:
    """Truncations inside the first chunk and its header, byte by byte: no crash."""
    data, chunks = small_log
    start, length = chunks[0]
    path = tmp_path / "cut.mcap"
    for end in [*range(0, start + 40, 2), *range(start + length - 20, start + length + 20, 2)]:
        path.write_bytes(data[:end])
        for salvage in (False, True):
            try:
                read_everything(path, salvage)
            except OccfuseError as err:
                assert_one_line(err)


# -- wrong schemas ----------------------------------------------------------------------------


def _store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def write_plain_mcap(
    path: Path, scan_schema: tuple[str, str, bytes] | None, encoding: str, payloads: list[bytes]
) -> Path:
    """Poses as they should be, and /scan on a channel whose schema or data is something else.

    ``scan_schema`` is (name, encoding, data) of the /scan channel's schema (None: no schema);
    ``encoding`` is its message encoding.
    """
    from mcap.writer import Writer

    store = _store()
    mk = rosbags_mk(store)
    pose_def, _ = store.generate_msgdef("geometry_msgs/msg/PoseStamped", ros_version=2)
    poses = [it for it in sample_items() if it.topic == "/pose"]
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="occfuse-tests")
        pose_sid = w.register_schema("geometry_msgs/msg/PoseStamped", "ros2msg", pose_def.encode())
        pose_cid = w.register_channel("/pose", "cdr", pose_sid)
        sid = w.register_schema(*scan_schema) if scan_schema is not None else 0
        cid = w.register_channel("/scan", encoding, sid)
        for it in poses:
            data = bytes(store.serialize_cdr(ros_message(mk, it), it.msgtype))
            w.add_message(pose_cid, it.log_time, data, it.log_time)
        for i, payload in enumerate(payloads):
            t = T0 + (i + 1) * 100 * MS + 3
            w.add_message(cid, t, payload, t)
        w.finish()
    return path


def _scan_payloads() -> list[bytes]:
    store = _store()
    mk = rosbags_mk(store)
    return [
        bytes(store.serialize_cdr(ros_message(mk, it), it.msgtype))
        for it in sample_items()
        if it.topic == "/scan"
    ]


def _pose_payloads() -> list[bytes]:
    store = _store()
    mk = rosbags_mk(store)
    return [
        bytes(store.serialize_cdr(ros_message(mk, it), it.msgtype))
        for it in sample_items()
        if it.topic == "/pose"
    ]


SCAN = "sensor_msgs/msg/LaserScan"


def _wrong_schemas() -> dict[str, tuple[tuple[str, str, bytes] | None, str, list[bytes]]]:
    store = _store()
    scan_def = store.generate_msgdef(SCAN, ros_version=2)[0].encode()
    pose_def = store.generate_msgdef("geometry_msgs/msg/PoseStamped", ros_version=2)[0].encode()
    scans = _scan_payloads()
    rng = np.random.default_rng(5)
    return {
        "another definition": ((SCAN, "ros2msg", b"int32 x\n"), "cdr", scans),
        "a pose's definition and data": ((SCAN, "ros2msg", pose_def), "cdr", _pose_payloads()),
        "a pose's definition, scan data": ((SCAN, "ros2msg", pose_def), "cdr", scans),
        "not UTF-8": ((SCAN, "ros2msg", b"\xff\xfe\x00{{"), "cdr", scans),
        "bad msg syntax": (
            (SCAN, "ros2msg", b"float32[ ranges\nstd_msgs/Header h\n"),
            "cdr",
            scans,
        ),
        "bad idl": ((SCAN, "ros2idl", b"module x { struct }"), "cdr", scans),
        "jsonschema over cdr": ((SCAN, "jsonschema", b"{}"), "cdr", scans),
        "json that is not": ((SCAN, "jsonschema", b"{}"), "json", [b"not json", b"[1, 2]"]),
        "json of other shape": (
            ("foxglove.LaserScan", "jsonschema", b"{}"),
            "json",
            [b'{"ranges": "x"}', b'{"timestamp": 5}'],
        ),
        "protobuf garbage": (
            ("foxglove.LaserScan", "protobuf", b"\x0a\x05hello"),
            "protobuf",
            scans,
        ),
        "no schema": (None, "cdr", scans),
        "random bytes": (
            (SCAN, "ros2msg", scan_def),
            "cdr",
            [rng.bytes(n) for n in (0, 3, 50, 400)],
        ),
        "truncated data": ((SCAN, "ros2msg", scan_def), "cdr", [b[: len(b) // 2] for b in scans]),
        "unknown encoding": ((SCAN, "ros2msg", scan_def), "flatbuffer", scans),
    }


WRONG = _wrong_schemas()


@pytest.mark.parametrize("case", list(WRONG))
def test_a_channel_whose_schema_is_not_what_it_claims(tmp_path: Path, case: str) -> None:
    log = write_plain_mcap(tmp_path / "wrong.mcap", *WRONG[case])
    with time_limit(30):
        for salvage in (False, True):
            try:
                read_everything(log, salvage)
            except OccfuseError as err:
                assert_one_line(err)
        out = tmp_path / "grid.npz"
        assert run_cli("info", log) == 0
        for flag in ([], ["--salvage"]):
            run_cli(
                "build-grid",
                log,
                "--sensor",
                "laser",
                "-o",
                out,
                "--resolution",
                "0.2",
                *flag,
                outputs=(out,),
            )
            out.unlink(missing_ok=True)
    assert temporaries(tmp_path) == []


def test_a_bad_schema_names_its_own_topic_and_spares_the_others(tmp_path: Path) -> None:
    """A LaserScan schema that cannot be parsed used to fail the first message of any topic."""
    log = write_plain_mcap(tmp_path / "wrong.mcap", *WRONG["not UTF-8"])
    with pytest.raises(OccfuseError, match=r"on /scan .*schema sensor_msgs/msg/LaserScan"):
        list(LogReader(log).read())
    poses = list(LogReader(log).read("/pose"))
    assert len(poses) == 3
    reader = LogReader(log, salvage=True)
    topics = [topic for topic, _ in reader.read()]
    assert topics == ["/pose"] * 3 and reader.salvage_report.undecodable == 3


@st.composite
def image_payload(draw: st.DrawFn) -> Image:
    """An image message as a camera driver might get it wrong: damaged, cut, mislabelled."""
    encoding = draw(
        st.sampled_from(["jpeg", "png", "rgb8", "bgr8", "mono8", "rgba8", "mono16", "yuv422", ""])
    )
    if encoding in ("jpeg", "png"):
        ok, buf = cv2.imencode(f".{'jpg' if encoding == 'jpeg' else 'png'}", textured_image(12, 16))
        assert ok
        data = bytearray(buf.tobytes())
        for offset in draw(st.lists(st.integers(0, len(data) - 1), max_size=3)):
            data[offset] = draw(st.integers(0, 255))
        data = data[: draw(st.integers(0, len(data)))]
        return Image(T0, "camera", encoding, bytes(data))
    width, height = draw(st.integers(0, 70)), draw(st.integers(0, 70))
    step = draw(st.integers(0, 300))
    data = draw(st.binary(max_size=2000))
    return Image(T0, "camera", encoding, data, width, height, step)


@settings(max_examples=60, **FUZZ)
@given(image=image_payload())
@pytest.mark.slow
def test_images_in_a_log_decode_or_raise_one_line(image: Image) -> None:
    with scratch() as folder, time_limit(20):
        path = folder / "images.mcap"
        with LogWriter(path) as w:
            w.write_image("/camera/image", image)
        for salvage in (False, True):
            try:
                read_everything(path, salvage)
            except OccfuseError as err:
                assert_one_line(err)


def test_an_image_claiming_too_many_pixels_is_a_decode_error() -> None:
    """A JPEG whose frame header says 65535 x 65535: OpenCV raised cv2.error."""
    data = bytearray(jpeg_bytes(textured_image()))
    sof = data.index(b"\xff\xc0")
    data[sof + 5 : sof + 9] = b"\xff\xff\xff\xff"
    with pytest.raises(OccfuseError, match="claims 65535x65535 pixels"):
        _ = Image(T0, "camera", "jpeg", bytes(data)).bgr


# ---------------------------------------------------------------------------------------------
# CARMEN text logs.

CARMEN_LINES = [
    "FLASER 5 1.0 2.0 3.0 4.0 5.0 1.0 2.0 0.1 1.0 2.0 0.1 1000.5 host 1000.6",
    "RLASER 3 1.0 2.0 3.0 1.0 2.0 0.1 1.0 2.0 0.1 1000.7 host 1000.8",
    "ROBOTLASER1 0 -1.5708 3.1416 0.7854 81.9 0.01 0 5 1.0 2.0 3.0 4.0 5.0 0 1.0 2.0 0.1 "
    "0.9 2.0 0.1 0.0 0.0 0.55 0.375 1000000 1001.0 host 1001.1",
    "ODOM 1.0 2.0 0.1 0.0 0.0 0.0 1002.0 host 1002.1",
    "TRUEPOS 1.0 2.0 0.1 1.0 2.0 0.1 1003.0 host 1003.1",
    "PARAM robot_frontlaser_offset 0.1",
    "PARAM laser_front_laser_fov 180",
    "PARAM robot_front_laser_max 50",
    "PARAM laser_rear_laser_fov 90",
    "# a comment",
    "",
    "NEFF 1 2 3",
    "SYNC x",
    "GPS 1 2",
]
NUMBERS = [
    "nan",
    "inf",
    "-inf",
    "NaN",
    "1e308",
    "1e400",
    "-1e400",
    "-1",
    "0",
    "-0",
    "3.5",
    "999999999",
    "-999999999",
    "1e20",
    "1e300",
    "18446744073709551616",
    "0x10",
    "1_0",
    "+5",
    "x",
    "\u0663",
]


@st.composite
def carmen_line(draw: st.DrawFn) -> str:
    tokens = draw(st.sampled_from(CARMEN_LINES)).split()
    for _ in range(draw(st.integers(0, 3))):
        if not tokens:
            break
        k = draw(st.integers(0, len(tokens) - 1))
        op = draw(st.sampled_from(["number", "token", "drop", "insert", "cut"]))
        if op == "number":
            tokens[k] = draw(st.sampled_from(NUMBERS))
        elif op == "token":
            tokens[k] = draw(st.text(min_size=1, max_size=6).filter(lambda t: t.split() == [t]))
        elif op == "drop":
            del tokens[k]
        elif op == "insert":
            tokens.insert(k, draw(st.sampled_from(NUMBERS)))
        else:
            tokens = tokens[:k]
    return " ".join(tokens)


@st.composite
def carmen_file(draw: st.DrawFn) -> bytes:
    text = "\n".join(draw(st.lists(carmen_line(), max_size=12)))
    if draw(st.booleans()):
        text += "\n" + draw(st.text(max_size=40))
    raw = text.encode("utf-8", "surrogatepass")
    packing = draw(st.sampled_from(["plain", "gz", "bz2"]))
    if packing == "gz":
        raw = gzip.compress(raw, mtime=0)
    elif packing == "bz2":
        raw = bz2.compress(raw)
    if raw and draw(st.integers(0, 3)) == 0:
        raw = raw[: draw(st.integers(0, len(raw) - 1))]
    if raw and draw(st.integers(0, 4)) == 0:
        out = bytearray(raw)
        out[draw(st.integers(0, len(out) - 1))] ^= 1 << draw(st.integers(0, 7))
        raw = bytes(out)
    return raw


def check_import(raw: bytes, name: str = "in.log") -> None:
    """Import ``raw``: a readable log, or an OccfuseError and no output (nor temporary)."""
    with scratch() as folder, time_limit(20):
        src, out = folder / name, folder / "out.mcap"
        src.write_bytes(raw)
        try:
            import_carmen(src, out)
        except OccfuseError as err:
            assert_one_line(err)
            assert not out.exists()
        else:
            read_everything(out, salvage=False)  # what it writes, occfuse reads
        assert temporaries(folder) == []


@settings(max_examples=120, **FUZZ)
@given(raw=carmen_file())
@pytest.mark.slow
def test_carmen_import_succeeds_or_raises_one_line(raw: bytes) -> None:
    check_import(raw)


@pytest.mark.parametrize(
    ("line", "malformed"),
    [
        ("FLASER 999999999 1 2 3 4 5 6 7 8 9 10 11", True),  # a count the line cannot hold
        ("ROBOTLASER1 0 0 3 0.1 80 0 0 999999999 1 2", True),
        ("FLASER 2 1.0 2.0 0 0 0 0 0 0 1e300 host 1", True),  # stamp: t * 1e9 overflows to inf
        ("FLASER 2 1.0 2.0 0 0 0 0 0 0 1e20 host 1", True),  # stamp: seconds beyond int32
        ("ODOM 1 2 0.1 0 0 0 1e300 host 1", True),
        ("TRUEPOS 1 2 0.1 1 2 0.1 1e20 host 1", True),
        (
            "ROBOTLASER1 0 -1.5 3.1 0.78 1e308 0 0 2 1 2 0 1 2 0.1 1 2 0.1 0 0 0.5 0.3 0 5 host 5",
            True,
        ),  # a max range float32 cannot hold
        ("FLASER 2 1e300 -1e300 0 0 0 0 0 0 5 host 1", False),  # ranges: inf and invalid
    ],
)
def test_carmen_out_of_range_numbers(tmp_path: Path, line: str, malformed: bool) -> None:
    """Found by the fuzz test: OverflowError and struct.error from the writer."""
    src, out = tmp_path / "in.log", tmp_path / "out.mcap"
    src.write_text(f"{CARMEN_LINES[0]}\n{line}\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no "overflow encountered in cast"
        report = import_carmen(src, out)
    assert report.malformed == int(malformed), report.summary()
    assert report.written["/scan"] >= 1
    read_everything(out, salvage=False)


@pytest.mark.parametrize(
    "param",
    ["laser_front_laser_fov nan", "robot_front_laser_max 1e400", "robot_frontlaser_offset inf"],
)
def test_carmen_non_finite_params_are_malformed(tmp_path: Path, param: str) -> None:
    src, out = tmp_path / "in.log", tmp_path / "out.mcap"
    src.write_text(f"PARAM {param}\n{CARMEN_LINES[0]}\n")
    report = import_carmen(src, out)
    assert report.malformed == 1 and report.malformed_lines[0][0] == 1


def test_carmen_corrupt_gzip_is_a_log_format_error(tmp_path: Path) -> None:
    """A flipped byte inside the deflate stream raised zlib.error."""
    raw = bytearray(gzip.compress(("\n".join(CARMEN_LINES) * 50).encode(), mtime=0))
    raw[len(raw) // 2] ^= 0xFF
    src, out = tmp_path / "in.log.gz", tmp_path / "out.mcap"
    src.write_bytes(bytes(raw))
    with pytest.raises(OccfuseError, match="cannot read"):
        import_carmen(src, out)
    assert not out.exists() and temporaries(tmp_path) == []


# ---------------------------------------------------------------------------------------------
# YAML configs: build-grid config, pipeline, world.

KEYS = [
    "grid",
    "resolution",
    "origin",
    "size",
    "extent_range",
    "poses",
    "topic",
    "max_gap",
    "laser",
    "sonar",
    "mount",
    "mounts",
    "model",
    "x",
    "y",
    "yaw",
    "filter",
    "camera",
    "mapping",
    "clamp_min",
    "inputs",
    "situations",
    "log",
    "pattern",
    "start",
    "goal",
    "matrix",
    "methods",
    "label",
    "sensors",
    "method",
    "stages",
    "build-grid",
    "name",
    "walls",
    "points",
    "obstacles",
    "polygon",
    "robot",
    "waypoints",
    "floor",
    "colour",
    "rgb",
    "bounds",
    "extends",
    "sonar_0",
    "config",
    "height",
    "faults",
]
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(
        [
            "laser",
            "sonar",
            "one-grid",
            "exact",
            ".inf",
            "nan",
            "1e-2",
            "/scan",
            "../x.mcap",
            "matte",
            "/dev/null",
            "x" * 300,
            "a\x00b",
        ]
    ),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(
            st.one_of(
                st.sampled_from(KEYS),
                st.text(max_size=5),
                st.integers(-3, 3),
                st.booleans(),
                st.none(),
            ),
            inner,
            max_size=5,
        ),
    ),
    max_leaves=20,
)
DOCUMENTS = st.one_of(st.dictionaries(st.sampled_from(KEYS), VALUES, max_size=6), VALUES)


def check_configs(path: Path) -> None:
    """The three loaders on one file: a value or a one-line OccfuseError, in bounded time."""
    loaders = (
        lambda: parse_section(BuildConfig, load_yaml(path), "", str(path)),
        lambda: load_pipeline(path),
        lambda: load_world(path),
    )
    with time_limit(20):
        for load in loaders:
            try:
                load()
            except OccfuseError as err:
                assert_one_line(err)


def dump(doc: Any) -> str:
    return yaml.safe_dump(doc, allow_unicode=True)


@settings(max_examples=150, **FUZZ)
@given(doc=DOCUMENTS)
@pytest.mark.slow
def test_random_yaml_documents(doc: Any) -> None:
    with scratch() as folder:
        path = folder / "config.yaml"
        path.write_text(dump(doc), encoding="utf-8", errors="surrogatepass")
        check_configs(path)


@settings(max_examples=100, **FUZZ)
@given(
    text=st.one_of(
        st.text(max_size=200), st.binary(max_size=200).map(lambda b: b.decode("latin-1"))
    )
)
def test_random_text_as_a_config(text: str) -> None:
    with scratch() as folder:
        path = folder / "config.yaml"
        path.write_bytes(text.encode("utf-8", "surrogatepass"))
        check_configs(path)


def _valid_documents() -> dict[str, Any]:
    from occfuse.sim.world import _load_merged

    pipe = yaml.safe_load((ROOT / "configs" / "paper-table1.yaml").read_text())
    for sit in pipe["inputs"]["situations"].values():
        for key in ("log", "pattern"):
            sit[key] = str(ROOT / "sample_logs" / Path(sit[key]).name)
    pipe["inputs"]["calibration"] = {
        k: str(ROOT / "sample_logs" / Path(v).name)
        for k, v in pipe["inputs"]["calibration"].items()
    }
    build = {
        "grid": {"resolution": 0.1, "origin": [0, 0], "size": [5, 5]},
        "poses": {"topic": "/amcl_pose", "max_gap": 0.3},
        "laser": {
            "topic": "/base_scan",
            "mount": {"x": 0.2, "y": 0.0, "yaw": 0.0},
            "model": {"clear_range": 6.0},
        },
        "sonar": {"model": {"max_range_policy": "clear"}, "mounts": {"sonar_0": {"x": 1}}},
        "mapping": {"clamp_min": 0.1},
        "camera": {"every": 2},
    }
    world = _load_merged(ROOT / "configs" / "worlds" / "normal.yaml", ())
    return {"build": build, "pipeline": pipe, "world": world}


VALID = _valid_documents()


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    if prefix:
        yield prefix
    items = (
        doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    )
    for key, value in items:
        yield from _paths(value, (*prefix, key))


@settings(max_examples=80, **FUZZ)
@given(data=st.data(), which=st.sampled_from(sorted(VALID)))
@pytest.mark.slow
def test_valid_configs_with_wrong_types_deep_inside(data: st.DataObject, which: str) -> None:
    """A shipped config with one to three values replaced, keys deleted or keys added."""
    doc = copy.deepcopy(VALID[which])
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(list(_paths(doc))))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        op = data.draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if op == "replace":
            parent[path[-1]] = data.draw(VALUES)
        elif op == "delete":
            del parent[path[-1]]
            break  # the drawn paths of the old shape are stale now
        elif isinstance(parent, dict):
            parent[data.draw(st.sampled_from([*KEYS, "bogus", 1, None]))] = data.draw(VALUES)
    with scratch() as folder:
        path_ = folder / "config.yaml"
        path_.write_text(dump(doc), encoding="utf-8", errors="surrogatepass")
        check_configs(path_)


def test_a_yaml_alias_bomb_is_refused_quickly(tmp_path: Path) -> None:
    """Eight levels of nine aliases: tiny as text, 9**8 items as data.

    ``repr`` of it for the message took seconds, nine times longer with each level more.
    """
    levels = ["&a0 [x, x, x, x, x, x, x, x, x]"]
    levels += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 8)]
    path = tmp_path / "bomb.yaml"
    path.write_text("grid: [" + ", ".join(levels) + "]\n")
    with time_limit(1), pytest.raises(OccfuseError, match="grid: expected a mapping"):
        parse_section(BuildConfig, load_yaml(path), "", str(path))


@pytest.mark.parametrize(
    "text",
    [
        'extends: "a\\0b"\n',
        f'extends: "{"x" * 5000}"\n',
        'extends: "/dev/null"\n',
        'extends: "."\n',
    ],
)
def test_world_extends_an_impossible_file(tmp_path: Path, text: str) -> None:
    path = tmp_path / "world.yaml"
    path.write_text(text)
    with time_limit(10), pytest.raises(OccfuseError) as info:
        load_world(path)
    assert_one_line(info.value)


def test_a_config_larger_than_any_config_is_refused_unread(tmp_path: Path) -> None:
    """The read is bounded: ``extends: /dev/zero`` read until memory ran out."""
    path = tmp_path / "huge.yaml"
    with path.open("wb") as f:
        f.truncate(MAX_CONFIG_BYTES + 1)  # sparse: no disk used
    with pytest.raises(OccfuseError, match="larger than"):
        load_yaml(path)


def test_pipeline_naming_an_impossible_file(tmp_path: Path) -> None:
    path = tmp_path / "pipe.yaml"
    doc = {
        "inputs": {"situations": {"a": {"log": "x" * 5000}}},
        "matrix": {"situations": ["a"], "methods": [{"label": "l", "sensors": ["laser"]}]},
    }
    path.write_text(dump(doc))
    with pytest.raises(OccfuseError, match="no such file"):
        load_pipeline(path)


def test_a_config_path_with_a_nul_byte(tmp_path: Path) -> None:
    with pytest.raises(OccfuseError, match="cannot read"):
        load_yaml(str(tmp_path / "a\x00b.yaml"))


def test_nan_floats_in_yaml_are_refused() -> None:
    assert math.isnan(yaml.safe_load("x: .nan")["x"])  # YAML has NaN ...
    with pytest.raises(OccfuseError, match="finite"):  # ... which a float key refuses
        parse_section(BuildConfig, {"grid": {"resolution": float("nan")}})
