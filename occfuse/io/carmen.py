"""CARMEN text logs (the Radish / Freiburg SLAM benchmark format) to ROS 2 MCAP.

One message per line, fields separated by white space, ``#`` starts a comment. Understood:

- ``FLASER n r1..rn x y theta odom_x odom_y odom_theta ipc_timestamp host logger_timestamp``
  (and ``RLASER``, the rear laser): ``x y theta`` is the laser's pose in the world (corrected by
  SLAM in corrected logs). The readings span 180 degrees unless ``PARAM`` says otherwise; beam
  ``i`` points at ``-fov/2 + i * step`` with CARMEN's step (:func:`beam_spacing`: 1 degree for
  180 or 181 readings, half a degree for 360 or 361, else ``fov / (n - 1)``).
- ``ROBOTLASER1 type start_angle fov angular_res max_range accuracy remission_mode n r1..rn m
  i1..im laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv forward_safety
  side_safety turn_axis timestamp host logger_timestamp``.
- ``ODOM x y theta tv rv accel ipc_timestamp host logger_timestamp``.
- ``TRUEPOS true_x true_y true_theta odom_x odom_y odom_theta ipc_timestamp host logger_ts``.
- ``PARAM name value ...``: ``robot_frontlaser_offset`` / ``robot_rearlaser_offset`` (the
  laser's offset along the robot's x axis, m), ``laser_front_laser_fov`` /
  ``laser_rear_laser_fov`` (degrees), ``robot_front_laser_max`` / ``laser_front_laser_max``
  (max range, m).
- ``NEFF``, ``SYNC``, ``NMEA-*`` and other known-but-unused types are skipped silently.

Output topics (docs/ARCHITECTURE.md): ``/scan`` (front laser; ``/scan_rear`` for the rear one),
``/pose`` (the robot pose: the laser pose less the laser's offset, or ROBOTLASER1's robot pose),
``/odom`` (ODOM), ``/truepos`` (TRUEPOS), ``/tf_static`` (base_link -> laser mountings).
Readings at or beyond a laser's no-return range become ``inf`` (REP 117: no return); the range
is ``--max-range``, else the log's PARAM, else detected on the readings in a first pass
(:mod:`occfuse.io.carmen_survey`), else 80 m. Malformed lines are
skipped and counted, with the first line numbers reported; a file with no CARMEN message is an
error. Input is streamed (plain, ``.gz`` or ``.bz2``, detected by magic bytes).
"""

from __future__ import annotations

import bz2
import gzip
import io
import math
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

from occfuse.errors import LogFormatError, escape
from occfuse.io.carmen_survey import NoReturn
from occfuse.io.log_writer import LogWriter, yaw_quaternion
from occfuse.types import LaserScan, PoseStamped, Transform

KNOWN_SKIPPED = {"NEFF", "SYNC", "NMEA-GGA", "NMEA-RMC", "GPS", "SONAR", "BUMPER", "IMU"}
LASER_TYPES = {"FLASER": "front", "RLASER": "rear"}


@dataclass
class ImportReport:
    """What an import read, wrote and skipped."""

    lines: int = 0
    messages: dict[str, int] = field(default_factory=dict)
    written: dict[str, int] = field(default_factory=dict)
    malformed: int = 0
    malformed_lines: list[tuple[int, str]] = field(default_factory=list)
    unknown: dict[str, int] = field(default_factory=dict)
    params: dict[str, str] = field(default_factory=dict)
    no_return: dict[str, NoReturn] = field(default_factory=dict)
    no_return_readings: dict[str, int] = field(default_factory=dict)
    odometry_only: bool = False

    def bad(self, lineno: int, why: str) -> None:
        """Count a malformed line (the first five are kept with their reason)."""
        self.malformed += 1
        if len(self.malformed_lines) < 5:
            self.malformed_lines.append((lineno, why))

    def summary(self) -> str:
        """One paragraph for the user."""
        written = ", ".join(f"{n} {k}" for k, n in sorted(self.written.items())) or "nothing"
        text = f"{self.lines} lines; wrote {written}"
        if self.malformed:
            where = "; ".join(f"line {n}: {escape(why)}" for n, why in self.malformed_lines)
            text += f"; skipped {self.malformed} malformed line(s) ({where})"
        if self.unknown:
            text += "; ignored unknown types " + ", ".join(
                f"{escape(k)} x{n}" for k, n in sorted(self.unknown.items())
            )
        for side, nr in sorted(self.no_return.items()):
            how = nr.source
            if nr.share is not None:
                how += f", {100 * nr.share:.1f} % of the readings"
            n = self.no_return_readings.get(side, 0)
            text += (
                f"; {side} laser no-return range {nr.range_m:g} m ({how}): "
                f"{n} readings written as inf (max range)"
            )
        for side, n in sorted(self.no_return_readings.items()):
            if side not in self.no_return and n:  # ROBOTLASER1 lines carry their own max range
                text += f"; {side} laser: {n} readings at the lines' max range written as inf"
        return text

    def odometry_warning(self) -> str | None:
        """The warning for a log whose poses are plain odometry, or None."""
        if not self.odometry_only:
            return None
        return (
            "the poses are plain odometry (every FLASER pose is the odometry's, no TRUEPOS): "
            "the map will drift and walls will smear; correct the poses with a SLAM tool first"
        )


def open_text(path: Path) -> IO[str]:
    """Open a plain, gzip or bzip2 text file by its magic bytes, streaming."""
    with path.open("rb") as f:
        head = f.read(3)
    if head[:2] == b"\x1f\x8b":
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8", errors="replace")
    if head == b"BZh":
        return io.TextIOWrapper(bz2.open(path, "rb"), encoding="utf-8", errors="replace")
    return path.open("r", encoding="utf-8", errors="replace")


@dataclass
class _Config:
    offsets: dict[str, float] = field(default_factory=lambda: {"front": 0.0, "rear": 0.0})
    fov_deg: dict[str, float] = field(default_factory=lambda: {"front": 180.0, "rear": 180.0})
    max_range: dict[str, float] = field(default_factory=lambda: {"front": 80.0, "rear": 80.0})


_FLOAT32_MAX = float(np.finfo(np.float32).max)
_MAX_STAMP_S = 2.0**31  # builtin_interfaces/Time.sec is an int32


def _floats(tokens: list[str]) -> np.ndarray:
    arr = np.array(tokens, dtype=np.float64)
    if not np.isfinite(arr).all():
        raise ValueError("non-finite number")
    return arr


def _finite(token: str) -> float:
    value = float(token)
    if not math.isfinite(value):
        raise ValueError(f"non-finite number {token!r}")
    return value


def beam_spacing(n: int, fov: float) -> float:
    """The angle between FLASER/RLASER beams, as CARMEN's reader has it (logtools'
    ``carmen_laser_guess_angle_increment``): a SICK over 180 degrees gives 180 or 181 beams
    1 degree apart and 360 or 361 half a degree apart (the 181st and 361st at +90 degrees);
    otherwise the beams span ``fov`` end to end (``fov / (n - 1)``)."""
    if abs(fov - math.pi) < 1e-9 and n in (180, 181):
        return math.pi / 180.0
    if abs(fov - math.pi) < 1e-9 and n in (360, 361):
        return math.pi / 360.0
    if abs(fov - math.radians(100.0)) < 1e-9 and n in (400, 401):
        return math.pi / 720.0
    return fov / (n - 1) if n > 1 else 0.0


class _Converter:
    """Turns parsed CARMEN records into messages on the writer."""

    def __init__(
        self,
        writer: LogWriter,
        report: ImportReport,
        max_range: float | None,
        limits: dict[str, float] | None = None,
    ) -> None:
        self.w, self.report = writer, report
        self.conf = _Config()
        self.conf.max_range.update(limits or {})
        if max_range is not None:
            self.conf.max_range = {"front": max_range, "rear": max_range}
        self.user_max = max_range
        self.mounts_written: set[str] = set()

    def count(self, topic: str) -> None:
        self.report.written[topic] = self.report.written.get(topic, 0) + 1

    def param(self, tokens: list[str]) -> None:
        if len(tokens) < 3:
            raise ValueError("PARAM needs a name and a value")
        name, value = tokens[1], tokens[2]
        self.report.params[name] = value
        side = "front" if "front" in name else "rear" if "rear" in name else None
        if side is None:
            return
        if name.endswith("laser_offset"):
            self.conf.offsets[side] = _finite(value)
        elif name.endswith("laser_fov"):
            fov = _finite(value)
            if not 0 < fov <= 360:
                raise ValueError(f"PARAM {name} {value}: a field of view is in (0, 360] degrees")
            self.conf.fov_deg[side] = fov
        elif name.endswith("laser_max") and self.user_max is None:
            limit = _finite(value)
            if not limit > 0:
                raise ValueError(f"PARAM {name} {value}: a laser's maximum range is positive")
            self.conf.max_range[side] = limit

    def _mount(self, side: str, stamp: int, offset: tuple[float, float, float]) -> None:
        frame = "laser" if side == "front" else "laser_rear"
        if frame in self.mounts_written:
            return
        self.mounts_written.add(frame)
        self.w.write_transforms(
            "/tf_static",
            [
                Transform(
                    stamp,
                    "base_link",
                    frame,
                    (offset[0], offset[1], 0.0),
                    yaw_quaternion(offset[2]),
                    True,
                )
            ],
            stamp,
        )
        self.count("/tf_static")

    def _scan(
        self, side: str, stamp: int, ranges: np.ndarray, start: float, inc: float, max_range: float
    ) -> None:
        # LaserScan holds float32: a value float32 cannot hold would fail in the writer
        if not all(abs(v) <= _FLOAT32_MAX for v in (start, inc, max_range)):
            raise ValueError(
                f"scan angle or max range out of float32 range ({start}, {inc}, {max_range})"
            )
        no_return = ranges >= max_range
        r = np.where(no_return, np.inf, np.maximum(ranges, -_FLOAT32_MAX))
        r = r.astype(np.float32)
        counts = self.report.no_return_readings
        counts[side] = counts.get(side, 0) + int(no_return.sum())
        frame = "laser" if side == "front" else "laser_rear"
        topic = "/scan" if side == "front" else "/scan_rear"
        self.w.write_scan(topic, LaserScan(stamp, frame, start, inc, 0.0, max_range, r))
        self.count(topic)

    def _pose(
        self, topic: str, stamp: int, x: float, y: float, yaw: float, frame: str = "map"
    ) -> None:
        pose = PoseStamped(stamp, frame, (x, y, 0.0), yaw_quaternion(yaw), "base_link")
        if topic == "/odom":
            self.w.write_odometry(topic, pose)
        else:
            self.w.write_pose(topic, pose)
        self.count(topic)

    def laser(self, tokens: list[str]) -> None:
        side = LASER_TYPES[tokens[0]]
        n = int(tokens[1])
        if n < 1 or len(tokens) != n + 11:
            raise ValueError(
                f"{tokens[0]} with {n} readings needs {n + 11} fields, has {len(tokens)}"
            )
        vals = _floats(tokens[2 : n + 8])
        stamp = _stamp(tokens[n + 8])
        ranges, (lx, ly, lth) = vals[:n], vals[n : n + 3]
        fov = math.radians(self.conf.fov_deg[side])
        off = self.conf.offsets[side]
        self._mount(side, stamp, (off, 0.0, 0.0))
        self._scan(side, stamp, ranges, -fov / 2.0, beam_spacing(n, fov), self.conf.max_range[side])
        if side == "front":
            self._pose("/pose", stamp, lx - off * math.cos(lth), ly - off * math.sin(lth), lth)

    def robotlaser(self, tokens: list[str]) -> None:
        n = int(tokens[8])
        m_index = 9 + n
        m = int(tokens[m_index])
        tail = m_index + 1 + m
        if n < 1 or m < 0 or len(tokens) != tail + 14:
            raise ValueError(
                f"ROBOTLASER1 with {n} readings and {m} remissions needs "
                f"{tail + 14} fields, has {len(tokens)}"
            )
        start, _fov, res, max_range = _floats(tokens[2:6])
        ranges = _floats(tokens[9 : 9 + n])
        lx, ly, lth, rx, ry, rth = _floats(tokens[tail : tail + 6])
        stamp = _stamp(tokens[tail + 11])
        c, s = math.cos(rth), math.sin(rth)
        dx, dy = lx - rx, ly - ry
        offset = (c * dx + s * dy, -s * dx + c * dy, _wrap(lth - rth))
        self._mount("front", stamp, offset)
        limit = self.user_max if self.user_max is not None else max_range
        self._scan("front", stamp, ranges, float(start), float(res), float(limit))
        self._pose("/pose", stamp, rx, ry, rth)

    def odom(self, tokens: list[str]) -> None:
        if len(tokens) != 10:
            raise ValueError(f"ODOM needs 10 fields, has {len(tokens)}")
        x, y, th = _floats(tokens[1:4])
        self._pose("/odom", _stamp(tokens[7]), x, y, th, "odom")

    def truepos(self, tokens: list[str]) -> None:
        if len(tokens) != 10:
            raise ValueError(f"TRUEPOS needs 10 fields, has {len(tokens)}")
        x, y, th = _floats(tokens[1:4])
        self._pose("/truepos", _stamp(tokens[7]), x, y, th)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _stamp(token: str) -> int:
    t = float(token)
    if not math.isfinite(t) or not 0 <= t < _MAX_STAMP_S:
        raise ValueError(f"bad timestamp {token!r}")
    return round(t * 1e9)


def _records(f: IO[str]) -> Iterator[tuple[int, list[str]]]:
    for lineno, line in enumerate(f, start=1):
        tokens = line.split()
        if tokens and not tokens[0].startswith("#"):
            yield lineno, tokens


READ_ERRORS = (OSError, EOFError, UnicodeError, gzip.BadGzipFile, zlib.error)
"""What reading a (compressed) text log can raise."""


def convert(
    f: IO[str],
    writer: LogWriter,
    report: ImportReport,
    path: Path,
    max_range: float | None = None,
    progress: Callable[[int], None] | None = None,
    limits: dict[str, float] | None = None,
) -> None:
    """Convert the records of the CARMEN text ``f`` (read from ``path``) into ``writer``.

    ``limits`` are the lasers' no-return ranges by side (from the first pass,
    :mod:`occfuse.io.carmen_survey`); ``max_range`` overrides them and the log's PARAM.
    Malformed lines are counted in ``report``; a file whose first lines hold no known message
    is a :class:`LogFormatError`.
    """
    conv = _Converter(writer, report, max_range, limits)
    handlers: dict[str, Callable[[list[str]], None]] = {
        "FLASER": conv.laser,
        "RLASER": conv.laser,
        "ROBOTLASER1": conv.robotlaser,
        "ODOM": conv.odom,
        "TRUEPOS": conv.truepos,
        "PARAM": conv.param,
    }
    for lineno, tokens in _records(f):
        report.lines = lineno
        kind = tokens[0]
        handler = handlers.get(kind)
        if handler is None:
            if kind not in KNOWN_SKIPPED:
                report.unknown[kind] = report.unknown.get(kind, 0) + 1
                if not report.messages and sum(report.unknown.values()) > 50:
                    raise LogFormatError(
                        "not a CARMEN log (no known message in its first lines)", path
                    )
            continue
        try:
            handler(tokens)
        except (ValueError, IndexError) as err:
            report.bad(lineno, str(err))
            continue
        report.messages[kind] = report.messages.get(kind, 0) + 1
        if progress is not None and lineno % 5000 == 0:
            progress(lineno)
