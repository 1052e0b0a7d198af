"""The ``build-grid`` stage: a log's range readings into one occupancy grid.

Joins the log reader, the pose track, the sensor mountings and the inverse sensor models of
:mod:`occfuse.core.sensors`. Several sensors go into the same grid (the paper's "one grid",
Section III-A); with ``filter_sonar`` the sonar readings are first filtered against the laser map
built so far (:mod:`occfuse.core.sensors.sonar_filter`). Messages are streamed in log-time order.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
from array import array
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from occfuse import __version__
from occfuse.config import load_yaml, parse_section, to_dict
from occfuse.core.camera.model import CameraRangeModel
from occfuse.core.camera.visibility import VisibilityParams
from occfuse.core.grid import Grid, GridSpec
from occfuse.core.mapping import LogOddsMap
from occfuse.core.poses import PoseTrack
from occfuse.core.sensors.laser import LaserModel, ReadingStats, classify, integrate_scan
from occfuse.core.sensors.sonar import (
    SonarModel,
    classify_ranges,
    integrate_readings,
    sane_geometry,
)
from occfuse.core.sensors.sonar_filter import (
    DECISIONS,
    FREE_ONLY,
    REMOVE,
    SonarFilter,
    classify_reading,
)
from occfuse.errors import LogFormatError, UsageError
from occfuse.io.logs import LogReader
from occfuse.types import Image, LaserScan, PoseStamped, RangeReading, Transform

log = logging.getLogger(__name__)

RANGE_SENSORS = ("laser", "sonar")
SENSORS = ("laser", "sonar", "camera")


@dataclass(frozen=True)
class GridSection:
    """Where the grid lies: ``origin`` and ``size`` (m), or from the trajectory.

    Without ``origin``/``size`` the grid covers the trajectory plus ``extent_range`` metres,
    with its origin on a multiple of ``resolution`` (so grids of one log align for fusion).
    """

    resolution: float = 0.05
    origin: tuple[float, float] | None = None
    size: tuple[float, float] | None = None
    extent_range: float = 8.0

    def __post_init__(self) -> None:
        if self.resolution <= 0 or self.extent_range < 0:
            raise ValueError("resolution must be > 0 and extent_range >= 0")
        if (self.origin is None) != (self.size is None):
            raise ValueError("give grid origin and size together, or neither")
        if self.size is not None and min(self.size) <= 0:
            raise ValueError("grid size must be positive")


@dataclass(frozen=True)
class PoseSection:
    """The pose topic (default: ``/pose`` if present, else the first pose topic)."""

    topic: str | None = None
    max_gap: float = 0.2  # s: readings farther than this from every pose are skipped


@dataclass(frozen=True)
class MountSection:
    """A sensor mounting on ``base_link`` (x, y in m, yaw in rad)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class LaserSection:
    """The laser: topic, mounting (default: from ``/tf_static``) and model."""

    topic: str | None = None
    mount: MountSection | None = None
    model: LaserModel = field(default_factory=LaserModel)


@dataclass(frozen=True)
class SonarSection:
    """The sonar: topic, mountings per frame id (default: from ``/tf_static``) and model."""

    topic: str | None = None
    mounts: dict[str, MountSection] = field(default_factory=dict)
    model: SonarModel = field(default_factory=SonarModel)


@dataclass(frozen=True)
class CameraOptions:
    """The camera part of ``build-grid``: topic, range, visibility (eq. 14-15), model (eq. 17)."""

    topic: str | None = None
    max_range: float = 5.0
    every: int = 1  # use every n-th image
    brightness: tuple[float, float] = (30.0, 230.0)  # frames whose floor view is darker or
    # brighter on average (0-255) are rejected as under- or overexposed; (0, 255) keeps all
    visibility: VisibilityParams = field(default_factory=VisibilityParams)
    model: CameraRangeModel = field(default_factory=CameraRangeModel)


@dataclass(frozen=True)
class MappingSection:
    """The probabilities cells are clamped between (no absorbing states)."""

    clamp_min: float = 0.02
    clamp_max: float = 0.98

    def __post_init__(self) -> None:
        if not 0 < self.clamp_min < 0.5 < self.clamp_max < 1:
            raise ValueError("need 0 < clamp_min < 0.5 < clamp_max < 1")


@dataclass(frozen=True)
class BuildConfig:
    """Everything ``build-grid`` can be told; a config file overrides what it names."""

    grid: GridSection = field(default_factory=GridSection)
    poses: PoseSection = field(default_factory=PoseSection)
    mapping: MappingSection = field(default_factory=MappingSection)
    laser: LaserSection = field(default_factory=LaserSection)
    sonar: SonarSection = field(default_factory=SonarSection)
    filter: SonarFilter = field(default_factory=SonarFilter)
    camera: CameraOptions = field(default_factory=CameraOptions)


def load_build_config(path: str | os.PathLike[str] | None) -> BuildConfig:
    """A :class:`BuildConfig` from a YAML file (all defaults without one)."""
    if path is None:
        return BuildConfig()
    return parse_section(BuildConfig, load_yaml(path), "", str(path))


@dataclass
class SensorHealth:
    """What happened to one sensor's readings."""

    messages: int = 0
    readings: ReadingStats = field(default_factory=ReadingStats)
    pose_gap: int = 0
    blind: int = 0  # readings of blind scans (see LaserModel.blind_fraction), not integrated
    blind_scans: int = 0
    filter: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """Plain data for meta and reports: counts, and each count's share of the readings."""
        total = self.readings.used + self.readings.max_range + self.readings.invalid
        total += self.pose_gap + self.blind + self.filter.get("removed", 0)
        d: dict[str, Any] = {
            "messages": self.messages,
            "readings": total,
            "used": self.readings.used,
            "max_range": self.readings.max_range,
            "invalid": self.readings.invalid,
            "pose_gap": self.pose_gap,
        }
        if self.blind_scans:
            d["blind"], d["blind_scans"] = self.blind, self.blind_scans
        if self.filter:
            d["filter"] = dict(self.filter)
        if total:
            keys = ("used", "max_range", "invalid", "pose_gap", "blind")
            d["share"] = {k: round(d[k] / total, 4) for k in keys if k in d}
            if "removed" in self.filter:
                d["share"]["filtered_out"] = round(self.filter["removed"] / total, 4)
        return d


@dataclass
class BuildResult:
    """The grid built, per-sensor health and the effective configuration."""

    grid: Grid
    health: dict[str, Any]  # SensorHealth per range sensor, the camera's health for the camera
    config: BuildConfig


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file or of a folder's files (sorted by name), hex."""
    p = Path(path)
    h = hashlib.sha256()
    files = sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
    for f in files:
        with f.open("rb") as fh:
            while block := fh.read(1 << 20):
                h.update(block)
    return h.hexdigest()


def read_poses(reader: LogReader, topic: str) -> PoseTrack:
    """The pose track of ``topic`` (PoseStamped-like messages), sorted by stamp.

    A pose with a NaN or infinite position or orientation (a localiser that lost track, a
    corrupt message) is skipped, with a warning that counts them: the readings around it take
    the neighbouring poses, or are refused by the pose-gap rule.
    """
    # typed arrays, not lists of Python floats: 32 B a pose, not ~250 (an hour at 20 Hz is 72k)
    stamps, xs, ys, yaws = array("q"), array("d"), array("d"), array("d")
    corrupt = 0
    for _, msg in reader.read(topic):
        if not isinstance(msg, PoseStamped):
            continue
        p = msg.to_2d()
        if not all(math.isfinite(v) for v in (p.x, p.y, p.yaw, *msg.orientation)):
            corrupt += 1
            continue
        stamps.append(msg.stamp_ns)
        xs.append(p.x)
        ys.append(p.y)
        yaws.append(p.yaw)
    if corrupt:
        log.warning(
            "%s: %d pose(s) on %s with NaN or infinite values skipped", reader.path, corrupt, topic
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


def _static_mounts(reader: LogReader) -> dict[str, Transform]:
    tf_topics = [t for t, info in reader.topics().items() if info.kind == "tf"]
    mounts: dict[str, Transform] = {}
    for _, transforms in reader.read(tf_topics):
        for tr in transforms:
            if tr.static:
                mounts[tr.child] = tr
    return mounts


class _Mounts:
    """Sensor frame -> (x, y, yaw) on base_link, from the config or ``/tf_static``."""

    def __init__(
        self, static: dict[str, Transform], config: dict[str, MountSection], path: Path
    ) -> None:
        self.static, self.config, self.path = static, config, path
        self.cache: dict[str, tuple[float, float, float]] = {}

    def get(self, frame: str, sensor: str) -> tuple[float, float, float]:
        hit = self.cache.get(frame)
        if hit is not None:
            return hit
        tf = self.static.get(frame)
        conf = self.config.get(frame) or self.config.get("*")
        key = f"{sensor}.mount" if sensor == "laser" else f"{sensor}.mounts.{frame}"
        if tf is not None and not all(math.isfinite(v) for v in (*tf.translation, *tf.rotation)):
            if conf is None:
                raise LogFormatError(
                    f"the static transform {tf.parent} -> {frame} has NaN or infinite values",
                    self.path,
                    f"give {key} (x, y, yaw) in the config",
                )
            tf = None  # the config's mount stands; nothing to compare it with
        if conf is not None:
            mount = (conf.x, conf.y, conf.yaw)
            if tf is not None:
                p = tf.to_2d()
                if max(abs(p.x - conf.x), abs(p.y - conf.y), abs(p.yaw - conf.yaw)) > 1e-3:
                    log.warning(
                        "%s: the config's mount of %s (%s) differs from /tf_static "
                        "(%.3f, %.3f, %.3f); using the config",
                        self.path,
                        frame,
                        mount,
                        p.x,
                        p.y,
                        p.yaw,
                    )
        elif tf is not None:
            if tf.parent not in ("base_link", "base_footprint"):
                log.warning(
                    "%s: %s is mounted on %s, taken as base_link", self.path, frame, tf.parent
                )
            p = tf.to_2d()
            mount = (p.x, p.y, p.yaw)
        else:
            raise LogFormatError(
                f"no static transform base_link -> {frame} for the {sensor}",
                self.path,
                f"give {key} (x, y, yaw) in the config",
            )
        self.cache[frame] = mount
        return mount


def compose(robot: np.ndarray, mount: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    """Sensor poses (n, 3) in the world from robot poses (n, 3) and a mounting (x, y, yaw),
    one for all, or one per row as an (n, 3) array."""
    m = np.asarray(mount, float).reshape(-1, 3)
    c, s = np.cos(robot[:, 2]), np.sin(robot[:, 2])
    return np.stack(
        [
            robot[:, 0] + c * m[:, 0] - s * m[:, 1],
            robot[:, 1] + s * m[:, 0] + c * m[:, 1],
            robot[:, 2] + m[:, 2],
        ],
        axis=1,
    )


def compose_one(
    robot: tuple[float, float, float], mount: tuple[float, float, float] | np.ndarray
) -> tuple[float, float, float]:
    """:func:`compose` for one robot pose and one mounting, in plain floats."""
    mx, my, myaw = (float(v) for v in np.asarray(mount, float).reshape(3))
    c, s = math.cos(robot[2]), math.sin(robot[2])
    return robot[0] + c * mx - s * my, robot[1] + s * mx + c * my, robot[2] + myaw


def grid_spec_for(track: PoseTrack, conf: GridSection) -> GridSpec:
    """The grid's spec: the config's, or the trajectory plus ``extent_range``, cell-aligned."""
    res = conf.resolution
    if conf.origin is not None and conf.size is not None:
        shape = (
            max(1, math.ceil(conf.size[1] / res - 1e-9)),
            max(1, math.ceil(conf.size[0] / res - 1e-9)),
        )
        return GridSpec(conf.origin, res, shape)
    lo = track.xy.min(axis=0) - conf.extent_range
    hi = track.xy.max(axis=0) + conf.extent_range
    origin = np.round(np.floor(lo / res) * res, 9)  # 9 decimals: no 0.150000000000002
    shape = np.ceil((hi - origin) / res - 1e-9).astype(int)
    if int(shape[0]) * int(shape[1]) > 400_000_000:
        raise UsageError(
            f"the grid would have {int(shape[0]) * int(shape[1])} cells",
            hint="set grid.origin and grid.size, or a coarser grid.resolution",
        )
    return GridSpec((float(origin[0]), float(origin[1])), res, (int(shape[1]), int(shape[0])))


def build_grid(
    log_path: str | os.PathLike[str],
    sensors: Iterable[str],
    config: BuildConfig | None = None,
    filter_sonar: bool = False,
    salvage: bool = False,
    progress: Callable[[float], None] | None = None,
    camera: str | os.PathLike[str] | Any = None,
    profile: Any = "gaussian",
    debug_dir: str | os.PathLike[str] | None = None,
    debug_frame: int = 0,
) -> BuildResult:
    """Build one occupancy grid from the sensors of a log.

    Parameters
    ----------
    log_path
        An ``.mcap`` file or rosbag2 folder.
    sensors
        Any of ``laser``, ``sonar``, ``camera``: all go into the same grid.
    config
        Models, topics, grid extent (defaults where ``None``).
    filter_sonar
        Filter the sonar readings with the laser before integrating them.
    progress
        Called with the fraction of the log's time span done.
    camera, profile
        With ``camera`` among the sensors: the camera file (``camera.yaml`` or a
        ``*.truth.yaml``) and the colour profile (``gaussian`` or ``profile.npz``).
    debug_dir, debug_frame
        Write the paper's Figs. 3-7 for camera frame ``debug_frame`` into ``debug_dir``.
    """
    config = config or BuildConfig()
    sensors = tuple(dict.fromkeys(sensors))
    for s in sensors:
        if s not in SENSORS:
            raise UsageError(f"unknown sensor {s!r}", hint="use laser, sonar and/or camera")
    if not sensors:
        raise UsageError("no sensor given", hint="pass --sensor laser, sonar or camera")
    if "camera" in sensors and camera is None:
        raise UsageError(
            "--sensor camera needs --camera CAMERA.yaml",
            hint="make one with occfuse calibrate, or give a *.truth.yaml",
        )
    if filter_sonar and "sonar" not in sensors:
        raise UsageError("--filter-sonar-with-laser needs --sensor sonar")
    reader = LogReader(log_path, salvage=salvage)
    need_laser = "laser" in sensors or filter_sonar
    topics: dict[str, str | None] = {
        "pose": reader.select_topic("pose", config.poses.topic),
        "laser": reader.select_topic("laser", config.laser.topic) if need_laser else None,
        "sonar": reader.select_topic("sonar", config.sonar.topic) if "sonar" in sensors else None,
    }
    track = read_poses(reader, reader.select_topic("pose", config.poses.topic))
    static = _static_mounts(reader)
    laser_mounts = {"*": config.laser.mount} if config.laser.mount else {}
    mounts = {
        "laser": _Mounts(static, laser_mounts, reader.path),
        "sonar": _Mounts(static, dict(config.sonar.mounts), reader.path),
    }
    spec = grid_spec_for(track, config.grid)
    clamp = (config.mapping.clamp_min, config.mapping.clamp_max)
    out = LogOddsMap(spec, *clamp)
    laser_only = out if sensors == ("laser",) else LogOddsMap(spec, *clamp)
    builder = _Builder(
        out,
        laser_only if filter_sonar else None,
        track,
        mounts,
        config,
        tuple(s for s in sensors if s in RANGE_SENSORS),
        int(config.poses.max_gap * 1e9),
    )
    wanted = [t for t in (topics["laser"], topics["sonar"]) if t is not None]
    cam = None
    if "camera" in sensors:
        from occfuse.camera_stage import integrate_camera

        cam = integrate_camera(
            reader, track, out, camera, profile, config.camera, int(config.poses.max_gap * 1e9)
        )
        if debug_dir is not None:
            cam.debug_index = debug_frame
        topics["camera"] = str(cam.topic)
        wanted.append(str(cam.topic))
    t_start, t_end = int(track.stamps_ns[0]), int(track.stamps_ns[-1])
    for i, (topic, msg) in enumerate(reader.read(wanted)):
        if topic == topics["laser"] and isinstance(msg, LaserScan):
            builder.scan(msg)
        elif topic == topics["sonar"] and isinstance(msg, RangeReading):
            builder.sonar(msg)
        elif cam is not None and topic == cam.topic and isinstance(msg, Image):
            cam.image(msg)
        if progress is not None and i % 200 == 0 and t_end > t_start:
            progress(min(max((msg_stamp(msg) - t_start) / (t_end - t_start), 0.0), 1.0))
    builder.flush()
    meta = {
        "occfuse_version": __version__,
        "stage": "build-grid",
        "sensors": list(sensors),
        "method": "one-grid-filtered" if filter_sonar else "one-grid",
        "filter_sonar_with_laser": filter_sonar,
        "topics": topics,
        "config": to_dict(config),
        "inputs": [{"path": str(log_path), "sha256": file_sha256(log_path)}],
        "health": {k: v.as_dict() for k, v in builder.health.items()},
    }
    health: dict[str, Any] = dict(builder.health)
    if cam is not None:
        meta["health"]["camera"] = cam.health.as_dict()
        meta["camera"] = {"camera": str(camera), "profile": str(profile)}
        health["camera"] = cam.health
        if debug_dir is not None and cam.debug:
            from occfuse.camera_stage import write_debug_images

            write_debug_images(debug_dir, cam.pipeline, *cam.debug)
    if salvage:
        meta["salvage"] = reader.salvage_report.summary()
    return BuildResult(out.to_grid(meta), health, config)


def msg_stamp(msg: Any) -> int:
    """A message's stamp (ns), 0 when it has none."""
    return int(getattr(msg, "stamp_ns", 0))


class _Builder:
    """Integrates scans and sonar rings as they stream by."""

    def __init__(
        self,
        out: LogOddsMap,
        laser_map: LogOddsMap | None,
        track: PoseTrack,
        mounts: dict[str, _Mounts],
        config: BuildConfig,
        sensors: tuple[str, ...],
        max_gap: int,
    ) -> None:
        self.out, self.laser_map, self.track = out, laser_map, track
        self.mounts, self.config, self.sensors, self.max_gap = mounts, config, sensors, max_gap
        self.health = {s: SensorHealth() for s in sensors}
        self.ring: list[RangeReading] = []

    def scan(self, scan: LaserScan) -> None:
        pose = self.track.pose_at(scan.stamp_ns, self.max_gap)
        in_out = "laser" in self.sensors
        if in_out:
            self.health["laser"].messages += 1
        if pose is None:
            if in_out:
                self.health["laser"].pose_gap += scan.ranges.shape[0]
            return
        model = self.config.laser.model
        _, maxr = classify(scan.ranges, scan.range_min, scan.range_max)
        if maxr.size >= 10 and np.count_nonzero(maxr) / maxr.size >= model.blind_fraction:
            # a blind laser (every beam at max range while surfaces are in range) would wipe the
            # map with free space: skip the scan and count it as a fault
            if in_out:
                self.health["laser"].blind_scans += 1
                self.health["laser"].blind += scan.ranges.shape[0]
            return
        args = (
            compose_one(pose, self.mounts["laser"].get(scan.frame_id, "laser")),
            scan.angles,
            scan.ranges,
            scan.range_min,
            scan.range_max,
            model,
        )
        if in_out:
            self.health["laser"].readings.add(integrate_scan(self.out, *args))
        if self.laser_map is not None and self.laser_map is not self.out:
            integrate_scan(self.laser_map, *args)

    def sonar(self, reading: RangeReading) -> None:
        if self.ring and self.ring[0].stamp_ns != reading.stamp_ns:
            self.flush()
        self.ring.append(reading)

    def flush(self) -> None:
        ring, self.ring = self.ring, []
        if not ring:
            return
        h = self.health["sonar"]
        h.messages += len(ring)
        stamps = np.array([r.stamp_ns for r in ring])
        robot, ok = self.track.lookup(stamps, self.max_gap)
        h.pose_gap += int((~ok).sum())
        ring = [r for r, good in zip(ring, ok, strict=True) if good]
        if not ring:
            return
        robot = robot[ok]
        mounts = np.array([self.mounts["sonar"].get(r.frame_id, "sonar") for r in ring])
        poses = compose(robot, mounts)
        ranges = np.array([r.range_m for r in ring])
        fov = np.array([r.field_of_view for r in ring])
        rmin = np.array([r.min_range for r in ring])
        rmax = np.array([r.max_range for r in ring])
        model = self.config.sonar.model
        use = np.ones(len(ring), bool)
        mark = np.ones(len(ring), bool)
        if self.laser_map is not None:
            use, mark = self._filter(poses, ranges, fov, rmin, rmax, h)
        stats = integrate_readings(
            self.out, poses[use], ranges[use], fov[use], rmin[use], rmax[use], model, mark[use]
        )
        h.readings.add(stats)
        if self.laser_map is not None:
            h.filter["removed"] = h.filter.get("removed", 0) + int((~use).sum())

    def _filter(
        self,
        poses: np.ndarray,
        ranges: np.ndarray,
        fov: np.ndarray,
        rmin: np.ndarray,
        rmax: np.ndarray,
        h: SensorHealth,
    ) -> tuple[np.ndarray, np.ndarray]:
        assert self.laser_map is not None
        model, params = self.config.sonar.model, self.config.filter
        echo, maxr = classify_ranges(ranges, rmin, rmax, model.max_range_margin)
        use = np.ones(ranges.shape, bool)
        mark = np.ones(ranges.shape, bool)
        width = fov
        if model.beam_width_deg is not None:
            width = np.full(fov.shape, math.radians(model.beam_width_deg))
        lmap = self.laser_map
        # readings of corrupt geometry are left to integrate_readings, which counts them invalid
        for k in np.flatnonzero((echo | maxr) & sane_geometry(poses, width)):
            d = classify_reading(
                lmap.logodds,
                lmap.spec,
                poses[k],
                float(ranges[k]),
                float(width[k]),
                float(rmin[k]),
                float(rmax[k]),
                bool(maxr[k]),
                params,
            )
            name = DECISIONS[d]
            if d != REMOVE:
                h.filter[name] = h.filter.get(name, 0) + 1
            use[k] = d != REMOVE
            mark[k] = d != FREE_ONLY
        return use, mark
