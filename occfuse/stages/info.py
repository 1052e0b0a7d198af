"""What a log holds: topics, types, counts, time spans, rates, frames, the TF tree, and the pose
source and sensor mounts ``build-grid`` would use by default.

The data behind ``occfuse info``. Message bytes are scanned once without decoding, except for
transform messages; frame ids of header-first ROS 2 messages are read straight from the CDR bytes.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

from occfuse.core.frames import static_chain_3d
from occfuse.core.sensors.camera.geometry import mount_from_optical
from occfuse.core.tf import TfBuilder
from occfuse.errors import OccfuseError
from occfuse.io import decode as dec
from occfuse.io.logs import LogReader
from occfuse.stages.build_config import PoseSection
from occfuse.stages.poses import Mounts, load_poses
from occfuse.types import Transform


@dataclass
class TopicSummary:
    """One topic of a log. Times are log times in ns; ``rate_hz`` is NaN below two distinct
    log times. ``stamps`` counts the distinct log times (messages come in log-time order, so a
    change from the topic's previous message is a new one)."""

    topic: str
    type: str
    encoding: str
    kind: str | None
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    frames: list[str] = field(default_factory=list)
    stamps: int = 0
    _previous_ns: int | None = field(default=None, repr=False)
    _first_key: int | None = field(default=None, repr=False)
    _last_key: int | None = field(default=None, repr=False)

    def add_time(self, log_time: int, stamp: int | None = None) -> None:
        """Count one message at ``log_time``, with header stamp ``stamp`` if it has one."""
        self.count += 1
        self.first_ns = log_time if self.first_ns is None else min(self.first_ns, log_time)
        self.last_ns = log_time if self.last_ns is None else max(self.last_ns, log_time)
        # the readings of a ring share a header stamp, though a recorder logs them apart
        key = stamp if stamp else log_time
        if key != self._previous_ns:
            self.stamps += 1
        self._previous_ns = key
        self._first_key = key if self._first_key is None else min(self._first_key, key)
        self._last_key = key if self._last_key is None else max(self._last_key, key)

    @property
    def rate_hz(self) -> float:
        """Mean rate of distinct stamps (header stamps, else log times) over their span
        (messages sharing a stamp, such as the readings of one sonar ring, count once); NaN
        when there is no second stamp."""
        if self.stamps < 2 or self._first_key is None or self._last_key is None:
            return math.nan
        span = (self._last_key - self._first_key) / 1e9
        return (self.stamps - 1) / span if span > 0 else math.nan


@dataclass
class LogInfo:
    """Summary of a whole log (see :func:`log_info`)."""

    path: str
    files: list[str]
    size_bytes: int
    profile: str
    library: str
    topics: list[TopicSummary]
    static_transforms: list[dict[str, Any]]
    frames: list[str]
    salvage: str | None = None
    tf_tree: list[dict[str, Any]] = field(default_factory=list)
    pose_source: dict[str, Any] = field(default_factory=dict)
    mounts: list[dict[str, Any]] = field(default_factory=list)

    @property
    def message_count(self) -> int:
        """Messages in the log."""
        return sum(t.count for t in self.topics)

    @property
    def start_ns(self) -> int | None:
        """Log time of the first message."""
        starts = [t.first_ns for t in self.topics if t.first_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        """Log time of the last message."""
        ends = [t.last_ns for t in self.topics if t.last_ns is not None]
        return max(ends) if ends else None

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``--json``; times in ns, rates in Hz (``null`` when undefined)."""
        start, end = self.start_ns, self.end_ns
        topics = []
        for t in self.topics:
            d = asdict(t)
            del d["stamps"], d["_previous_ns"]
            d["rate_hz"] = None if math.isnan(t.rate_hz) else round(t.rate_hz, 6)
            topics.append(d)
        return {
            "path": self.path,
            "files": self.files,
            "size_bytes": self.size_bytes,
            "profile": self.profile,
            "library": self.library,
            "message_count": self.message_count,
            "start_ns": start,
            "end_ns": end,
            "duration_s": None if start is None or end is None else (end - start) / 1e9,
            "topics": topics,
            "frames": self.frames,
            "static_transforms": self.static_transforms,
            "tf_tree": self.tf_tree,
            "pose_source": self.pose_source,
            "mounts": self.mounts,
            "salvage": self.salvage,
        }


def log_info(
    path: str | os.PathLike[str],
    salvage: bool = False,
    progress: Callable[[int], None] | None = None,
) -> LogInfo:
    """Scan a log and summarise it.

    Parameters
    ----------
    path
        An ``.mcap`` file or rosbag2 folder.
    salvage
        Summarise what is readable of a damaged file instead of failing.
    progress
        Called with the number of messages scanned so far, every 1,000 messages.
    """
    reader = LogReader(path, salvage=salvage)
    topics = {
        name: TopicSummary(name, t.msgtype, t.message_encoding, t.kind)
        for name, t in reader.topics().items()
    }
    frames: dict[str, set[str]] = {name: set() for name in topics}
    tf_topics = {n for n, t in topics.items() if t.kind == dec.TF}
    static: dict[tuple[str, str], dict[str, Any]] = {}
    for i, raw in enumerate(reader.raw_messages()):
        t = topics[raw.topic]
        head = dec.cdr_header(raw.data) if dec.header_first(t.type) else None
        t.add_time(raw.log_time, head[0] if head is not None else None)
        if head is not None:
            frames[raw.topic].add(head[1])
        if progress is not None and i % 1000 == 0:
            progress(i)
    tree = TfBuilder(reader.path)
    tree_error: OccfuseError | None = None
    static_tr: dict[str, Transform] = {}
    if tf_topics:
        for topic, transforms in reader.read(sorted(tf_topics)):
            for tr in transforms:
                frames[topic].update((tr.parent, tr.child))
                if tr.static:
                    static[(tr.parent, tr.child)] = _transform_dict(tr)
                    static_tr[tr.child] = tr
                try:
                    tree.add(tr)
                except OccfuseError as err:  # a broken tree: shown, not fatal for info
                    tree_error = tree_error or err
    for name, t in topics.items():
        t.frames = sorted(frames[name], key=natural_key)
    all_frames = sorted(set().union(*frames.values()), key=natural_key) if frames else []
    size = sum(os.path.getsize(f) for f in reader.files)
    report = reader.salvage_report.summary() if salvage else None
    summary = LogInfo(
        str(path),
        [str(f) for f in reader.files],
        size,
        reader.profile,
        reader.library,
        list(topics.values()),
        list(static.values()),
        all_frames,
        report,
    )
    _what_build_grid_uses(summary, reader, tree, static_tr, tree_error, topics)
    return summary


def _what_build_grid_uses(
    summary: LogInfo,
    reader: LogReader,
    builder: TfBuilder,
    static: dict[str, Transform],
    tree_error: OccfuseError | None,
    topics: dict[str, TopicSummary],
) -> None:
    """The TF tree, and the pose source and sensor mounts build-grid would use by default."""
    try:
        if tree_error is not None:
            raise tree_error
        tree = builder.build()
    except OccfuseError as err:
        summary.pose_source = {"source": None, "error": str(err)}
        return
    summary.tf_tree = [
        {
            "parent": e.parent,
            "child": e.child,
            "static": e.static,
            "rate_hz": None if e.rate_hz is None else round(e.rate_hz, 6),
        }
        for e in sorted(
            tree.edges.values(), key=lambda e: (natural_key(e.parent), natural_key(e.child))
        )
    ]
    try:
        poses = load_poses(reader, PoseSection())
    except OccfuseError as err:
        summary.pose_source = {"source": None, "error": str(err)}
        return
    summary.pose_source = {**poses.source.as_dict(), "text": poses.source.describe()}
    mounts = Mounts(poses.tree, poses.source.base_frame, {}, reader.path)
    read: set[str] = set()
    for kind in (dec.LASER, dec.SONAR):
        if any(t.kind == kind for t in topics.values()):
            read.update(reader.select_topics(kind))
    for t in topics.values():
        if t.kind not in (dec.LASER, dec.SONAR, dec.IMAGE):
            continue
        for frame in t.frames:
            row: dict[str, Any] = {"topic": t.topic, "frame": frame}
            if t.kind != dec.IMAGE:
                row["read"] = t.topic in read  # by build-grid without laser/sonar.topic
            if t.kind == dec.IMAGE:  # a camera's optical frame: where it looks, in 3-D
                chain = static_chain_3d(static, poses.source.base_frame, frame)
                if chain is None:
                    row["error"] = f"no static TF chain {poses.source.base_frame} -> {frame}"
                else:
                    (x, y, z), q = chain
                    pitch, yaw = mount_from_optical(q)
                    row["mount"] = {"x": x, "y": y, "z": z, "yaw": yaw, "pitch": pitch}
                summary.mounts.append(row)
                continue
            try:
                x, y, yaw = mounts.get(frame, t.kind)
                row["mount"] = {"x": x, "y": y, "yaw": yaw}
                if t.kind == dec.LASER and mounts.mirrored(frame):
                    row["mount"]["upside_down"] = True  # its scans are mapped mirrored
            except OccfuseError as err:
                row["error"] = str(err)
            summary.mounts.append(row)


def natural_key(text: str) -> list[Any]:
    """Sort key that orders ``sonar_2`` before ``sonar_10``."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", text)]


def _transform_dict(tr: Any) -> dict[str, Any]:
    pose = tr.to_2d()
    return {
        "parent": tr.parent,
        "child": tr.child,
        "translation": list(tr.translation),
        "rotation": list(tr.rotation),
        "yaw_deg": round(math.degrees(pose.yaw), 6),
    }
