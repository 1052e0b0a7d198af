"""Where a log's robot poses come from, and where its sensors sit on the robot.

A robot log carries its poses in one of several ways: a pose topic (a localiser's
``PoseStamped``-like output), the TF tree (``map -> odom -> base_link``, as ROS 2 robots
record them), or only odometry. :func:`load_poses` picks the source (``poses.source`` in the
build config, ``--pose-source`` on the command line; ``auto`` by default), reads the poses and
the TF tree in one pass over the log, and says which source it used and why. Sensor mounts
come from the TF tree, along chains of any depth from the base frame (:class:`Mounts`).
"""

from __future__ import annotations

import logging
import math
from array import array
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occfuse.core.poses import ConstantTrack, PoseTrack
from occfuse.core.tf import TfBuilder, TfTrack, TfTree
from occfuse.errors import LogFormatError, UsageError
from occfuse.io.logs import DEFAULT_TOPICS, LogReader, TopicInfo, avoided
from occfuse.stages.build_config import MountSection, PoseSection
from occfuse.types import Pose2D, PoseStamped

log = logging.getLogger(__name__)

Track = PoseTrack | TfTrack | ConstantTrack
_ODOM_WARNING = (
    "the poses are plain odometry: the map will drift and smear (record a localiser's poses, "
    "map -> odom on /tf, or give --pose-source static for a stationary sensor)"
)


@dataclass(frozen=True)
class PoseSource:
    """The source a build used: its kind, topic or frames, and a warning when it is odometry."""

    kind: str  # topic, tf, odom, static
    topic: str | None = None
    fixed_frame: str | None = None
    base_frame: str = "base_link"
    warning: str | None = None

    def describe(self) -> str:
        """One line for ``info`` and the logs."""
        if self.kind == "tf":
            what = f"TF {self.fixed_frame} -> {self.base_frame}"
        elif self.kind == "static":
            what = "static (a stationary sensor)"
        else:
            what = f"{'odometry topic' if self.kind == 'odom' else 'pose topic'} {self.topic}"
        return what + (f" (warning: {self.warning})" if self.warning else "")

    def as_dict(self) -> dict[str, Any]:
        """Plain data for provenance."""
        d: dict[str, Any] = {"source": self.kind}
        if self.topic is not None:
            d["topic"] = self.topic
        if self.kind == "tf":
            d["fixed_frame"] = self.fixed_frame
        d["base_frame"] = self.base_frame
        if self.warning:
            d["warning"] = self.warning
        return d


@dataclass
class Poses:
    """The track, the TF tree and the source they came from."""

    track: Track
    tree: TfTree
    source: PoseSource


def default_base_frame(tree: TfTree, section: PoseSection) -> str:
    """``poses.base_frame``, else ``base_link``, or ``base_footprint`` when only it is known."""
    if section.base_frame:
        return section.base_frame
    frames = tree.frames
    if "base_link" not in frames and "base_footprint" in frames:
        return "base_footprint"
    return "base_link"


def load_poses(reader: LogReader, section: PoseSection) -> Poses:
    """Read the poses of the source ``section`` names (or finds) and the TF tree, in one pass.

    Raises
    ------
    TopicNotFoundError, LogFormatError, UsageError
        The source asked for is not in the log (the message lists what is), or ``auto`` finds
        no source at all.
    """
    topics = reader.topics()
    if not topics and section.source != "static":
        salvaged = reader.salvage_report.summary() if reader.salvage else ""
        raise LogFormatError(
            f"the log holds no message{'; salvage: ' + salvaged if salvaged else ''}",
            reader.path,
            "record the robot's topics into it, or copy it again from the robot",
        )
    tf_topics = sorted(t for t, info in topics.items() if info.kind == "tf")
    kind = section.source
    pose_topic = None
    if kind == "topic" or (kind == "auto" and section.topic is not None):
        kind, pose_topic = "topic", reader.select_topic("pose", section.topic)
    elif kind == "odom":
        pose_topic = reader.select_topic("odom", section.topic)
    elif kind == "auto":
        pose_topic = robot_pose_topic(topics)
    poses, transforms = _read(reader, pose_topic, tf_topics)
    tree = transforms.build()
    base = default_base_frame(tree, section)
    if kind == "auto" and pose_topic is not None:
        # a localiser's TF map -> base is the robot's pose (REP 105): it comes first
        localiser = section.fixed_frame or "map"
        if localiser != base and tree.chain(localiser, base) is not None:
            try:
                return _tf_poses(reader, tree, localiser, base)
            except LogFormatError:  # a chain never whole at one time: the topic then
                pass
        kind = "topic"
    if kind in ("topic", "odom"):
        assert pose_topic is not None
        warning = _ODOM_WARNING if kind == "odom" else None
        if warning:
            log.warning("%s: %s", reader.path, warning)
        track = _track(reader, pose_topic, poses, tree, base)
        return Poses(track, tree, PoseSource(kind, pose_topic, None, base, warning))
    if kind == "static":
        m = section.static or MountSection()
        return Poses(ConstantTrack(m.x, m.y, m.yaw), tree, PoseSource("static", base_frame=base))
    if kind == "tf":
        fixed = section.fixed_frame or _fixed_frame(tree, base)
        if fixed is None or tree.chain(fixed, base) is None:
            raise LogFormatError(
                f"no TF chain from {section.fixed_frame or 'map or odom'} to {base}",
                reader.path,
                _frames_hint(tree),
            )
        return _tf_poses(reader, tree, fixed, base)
    # auto without a pose topic: TF from map, else from odom, else an odometry topic
    fixed = section.fixed_frame or _fixed_frame(tree, base)
    if fixed is not None and tree.chain(fixed, base) is not None:
        return _tf_poses(reader, tree, fixed, base)
    odom = [t for t, info in topics.items() if info.kind == "odom"]
    if odom:
        topic = reader.select_topic("odom", None)
        log.warning("%s: %s", reader.path, _ODOM_WARNING)
        odom_poses, _ = _read(reader, topic, [])
        track = _track(reader, topic, odom_poses, tree, base)
        return Poses(track, tree, PoseSource("odom", topic, None, base, _ODOM_WARNING))
    raise UsageError(
        "no pose source: no pose topic, no TF chain from map or odom to "
        f"{base}, no odometry topic (topics present: {', '.join(topics) or 'none'})",
        reader.path,
        "give --pose-source static (and poses.static in the config) for a stationary sensor, "
        "or --base-frame for another robot frame",
    )


def robot_pose_topic(topics: Mapping[str, TopicInfo]) -> str | None:
    """The pose topic ``auto`` reads: ``/pose`` if present, else the first pose topic that is
    not a command (``/goal_pose``, ``/move_base_simple/goal``, ``/initialpose``); None if none.
    """
    of_kind = [t for t, info in topics.items() if info.kind == "pose"]
    if DEFAULT_TOPICS["pose"] in of_kind:
        return DEFAULT_TOPICS["pose"]
    robot = [t for t in of_kind if not avoided("pose", t)]  # a goal is no robot pose
    return robot[0] if robot else None


def _fixed_frame(tree: TfTree, base: str) -> str | None:
    """``map`` if it reaches the base frame, else ``odom``, else None."""
    for frame in ("map", "odom"):
        if frame != base and tree.chain(frame, base) is not None:
            return frame
    return None


def _frames_hint(tree: TfTree) -> str:
    frames = ", ".join(sorted(tree.frames)) or "none"
    return f"frames in the TF tree: {frames}; give --fixed-frame and --base-frame"


def _tf_poses(reader: LogReader, tree: TfTree, fixed: str, base: str) -> Poses:
    warning = _ODOM_WARNING if fixed == "odom" else None
    if warning:
        log.warning("%s: %s", reader.path, warning)
    track = TfTrack.of(tree, fixed, base)
    if len(track) == 0:
        raise LogFormatError(
            f"the TF chain {fixed} -> {base} has no time at which all its transforms are known",
            reader.path,
            "check that every dynamic transform of the chain is recorded over the same time",
        )
    return Poses(track, tree, PoseSource("tf", None, fixed, base, warning))


def _read(
    reader: LogReader, pose_topic: str | None, tf_topics: list[str]
) -> tuple[list[PoseStamped], TfBuilder]:
    """The pose messages and every transform (streamed into a tree builder), in one pass."""
    poses: list[PoseStamped] = []
    transforms = TfBuilder(reader.path)
    tf_set = set(tf_topics) - {pose_topic}
    wanted = ([pose_topic] if pose_topic else []) + sorted(tf_set)
    if not wanted:
        return poses, transforms
    for name, msg in reader.read(wanted):
        if name in tf_set:
            for tr in msg:
                transforms.add(tr)
        elif isinstance(msg, PoseStamped):
            poses.append(msg)
    return poses, transforms


def read_poses(reader: LogReader, topic: str) -> PoseTrack:
    """The pose track of a PoseStamped-like (or odometry) topic."""
    return _track(reader, topic, _read(reader, topic, [])[0])


def _base_in(tree: TfTree, base: str | None, frame: str) -> tuple[float, float, float] | None:
    """The pose of ``base`` in ``frame`` through static TF (None when none links them)."""
    if base is None or not tree.is_static(frame, base):
        return None
    return tree.lookup_one(frame, base, 0)


def _track(
    reader: LogReader,
    topic: str,
    messages: list[PoseStamped],
    tree: TfTree | None = None,
    base: str | None = None,
) -> PoseTrack:
    """The pose track of ``messages`` (of ``topic``), sorted by stamp.

    A pose with a NaN or infinite position or orientation, or a zero quaternion (a localiser
    that lost track, a corrupt message) is skipped, with a warning that counts them: the
    readings around it take the neighbouring poses, or are refused by the pose-gap rule.
    With ``tree``, a pose of another frame than ``base`` (an Odometry's ``child_frame_id``) is
    moved to ``base`` through static TF, or taken as it is with a warning when none links them.
    """
    # typed arrays, not lists of Python floats: 32 B a pose, not ~250 (an hour at 20 Hz is 72k)
    stamps, xs, ys, yaws = array("q"), array("d"), array("d"), array("d")
    corrupt = 0
    offsets: dict[str, tuple[float, float, float] | None] = {}  # child frame -> base in it
    for msg in messages:
        p = msg.to_2d()
        if not all(np.isfinite((p.x, p.y, p.yaw, *msg.orientation))):
            corrupt += 1
            continue
        child = msg.child_frame_id
        if tree is not None and child and child != base:
            # an Odometry's pose is its child frame's (a tracking camera's, say): the base's
            # is that pose composed with the base's pose in the child frame, from static TF
            if child not in offsets:
                offsets[child] = _base_in(tree, base, child)
            off = offsets[child]
            if off is not None:
                c, sn = math.cos(p.yaw), math.sin(p.yaw)
                x, y = p.x + c * off[0] - sn * off[1], p.y + sn * off[0] + c * off[1]
                p = Pose2D(x, y, math.remainder(p.yaw + off[2], math.tau))
        stamps.append(msg.stamp_ns)
        xs.append(p.x)
        ys.append(p.y)
        yaws.append(p.yaw)
    for child, off in offsets.items():
        if off is None:
            log.warning(
                "%s: the poses on %s are of frame %s, and no static TF links it to %s: they "
                "are taken as %s's (give poses.base_frame, or record the transform)",
                reader.path, topic, child, base, base,
            )  # fmt: skip
    if corrupt:
        log.warning(
            "%s: %d pose(s) on %s with NaN or infinite values or a zero quaternion skipped",
            reader.path,
            corrupt,
            topic,
        )
    if not stamps:
        what = "has no messages" if not corrupt else "has no finite pose"
        raise LogFormatError(
            f"pose topic {topic} {what}",
            reader.path,
            "choose another pose topic with poses.topic in the config",
        )
    try:
        return PoseTrack.from_arrays(
            np.frombuffer(stamps, np.int64),
            np.frombuffer(xs),
            np.frombuffer(ys),
            np.frombuffer(yaws),
        )
    except Exception as err:
        raise LogFormatError(f"poses on {topic}: {err}", reader.path) from err


class Mounts:
    """Sensor frame -> (x, y, yaw) on the base frame: the config's, or the TF tree's.

    The TF tree is searched along chains of any depth; a sensor in the base frame itself is at
    the origin. A sensor whose frame does not reach the base frame but has a static transform
    of its own is taken as mounted on the base frame (with a warning), as older logs need.
    """

    def __init__(
        self, tree: TfTree, base: str, config: Mapping[str, MountSection], path: Path
    ) -> None:
        self.tree, self.base, self.config, self.path = tree, base, config, path
        self.cache: dict[str, tuple[float, float, float]] = {}
        self.flips: dict[str, bool] = {}

    def mirrored(self, frame: str) -> bool:
        """Whether the sensor in ``frame`` hangs upside down (roll or pitch 180 degrees in TF):
        its planar scan is then mirrored (beam angle ``a`` points at ``-a`` on the robot), as
        laser_geometry's projection through the full transform has it."""
        hit = self.flips.get(frame)
        if hit is None:
            hit = self.flips[frame] = frame != self.base and self.tree.mirrored(self.base, frame)
        return hit

    def get(self, frame: str, sensor: str) -> tuple[float, float, float]:
        hit = self.cache.get(frame)
        if hit is not None:
            return hit
        conf = self.config.get(frame) or self.config.get("*")
        key = f"{sensor}.mount" if sensor == "laser" else f"{sensor}.mounts.{frame}"
        from_tf, why = self._from_tree(frame)
        if conf is not None:
            mount = (conf.x, conf.y, conf.yaw)
            if from_tf is not None:
                x, y, yaw = from_tf
                if max(abs(x - conf.x), abs(y - conf.y), abs(yaw - conf.yaw)) > 1e-3:
                    log.warning(
                        "%s: the config's mount of %s (%s) differs from TF "
                        "(%.3f, %.3f, %.3f); using the config",
                        self.path,
                        frame,
                        mount,
                        x,
                        y,
                        yaw,
                    )
        elif from_tf is not None:
            mount = from_tf
        else:
            raise LogFormatError(
                why or f"no static transform {self.base} -> {frame} for the {sensor}",
                self.path,
                f"give {key} (x, y, yaw) in the config",
            )
        self.cache[frame] = mount
        return mount

    def _from_tree(self, frame: str) -> tuple[tuple[float, float, float] | None, str | None]:
        """The mount through the tree, or None and why not."""
        if frame == self.base:
            return (0.0, 0.0, 0.0), None
        edge = self.tree.edges.get(frame)
        if edge is not None and not np.isfinite(edge.poses).all():
            return None, (
                f"the static transform {edge.parent} -> {frame} has NaN or infinite values"
                " or a zero quaternion"
            )
        chain = self.tree.chain(self.base, frame)
        if chain is not None:
            moving = [e for e, _ in chain if not e.static]
            if moving:
                e = moving[0]
                return None, (
                    f"the {frame} frame moves on {self.base} (dynamic transform {e.parent} -> "
                    f"{e.child}): occfuse maps sensors fixed on the robot"
                )
            return self.tree.static_pose(self.base, frame), None
        if edge is not None and edge.static:
            log.warning(
                "%s: %s is mounted on %s, taken as %s", self.path, frame, edge.parent, self.base
            )
            x, y, yaw = edge.poses[0]
            return (float(x), float(y), float(yaw)), None
        return None, None
