"""``build-grid``: a log's range and camera readings into occupancy grids.

Joins the log reader, the pose track, the sensor mountings and the inverse sensor models of
:mod:`occfuse.core.sensors`. Several sensors go into the same grid (the paper's "one grid",
Section III-A); with ``filter_sonar`` the sonar readings are first filtered against the laser map
built so far (:mod:`occfuse.core.sensors.sonar_filter`). Messages are streamed in log-time order.

:func:`build_sources` builds several grids of one log in one pass (what ``fuse LOG`` and
``occfuse run`` need: a sonar grid filtered by the laser and the laser grid share the same laser
map); :func:`build_grid` is the one grid of ``build-grid``; :func:`build_grid_to_files` the
command.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from occfuse import __version__
from occfuse.config import to_dict
from occfuse.core.frames import compose, compose_one
from occfuse.core.fusion.methods import Source
from occfuse.core.grid import Grid, GridSpec
from occfuse.core.mapping import LogOddsMap
from occfuse.core.sensors.footprint import clear_footprint, footprint_window
from occfuse.core.sensors.laser import ReadingStats, integrate_scan, is_blind
from occfuse.core.sensors.sonar import classify_ranges, integrate_readings, sane_geometry
from occfuse.core.sensors.sonar_filter import DECISIONS, FREE_ONLY, REMOVE, classify_readings
from occfuse.errors import GridError, LogFormatError, UsageError
from occfuse.io.hashing import file_sha256
from occfuse.io.logs import LogReader
from occfuse.stages.build_config import (
    RANGE_SENSORS,
    SENSORS,
    BuildConfig,
    GridSection,
    load_build_config,
    with_poses,
)
from occfuse.stages.outputs import GridOutputs
from occfuse.stages.poses import Mounts, Track, load_poses
from occfuse.types import Image, LaserScan, RangeReading

log = logging.getLogger(__name__)

PathLike = str | os.PathLike[str]


@dataclass
class BuildResult:
    """One grid built: the grid (its ``meta`` is the provenance), per-sensor health, config.

    ``health`` holds a :class:`SensorHealth` per range sensor and the camera's
    :class:`~occfuse.stages.camera.CameraHealth`; ``debug_images`` the paper's Figs. 3-7 of one
    camera frame when they were asked for.
    """

    grid: Grid
    health: dict[str, Any]
    config: BuildConfig
    debug_images: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def poses(self) -> dict[str, Any]:
        """Where the poses came from (source, topic or frames, a warning), as recorded."""
        return dict(self.grid.meta.get("poses") or {})

    def health_dicts(self) -> dict[str, dict[str, Any]]:
        """The health as plain data (what the grid's provenance records)."""
        return {k: v.as_dict() for k, v in self.health.items()}


@dataclass(frozen=True)
class CameraInputs:
    """The camera file (``camera.yaml`` or a ``*.truth.yaml``), the colour profile (``gaussian``
    or ``profile.npz``) and, for ``--debug-dir``, which used frame to show."""

    camera: Any
    profile: Any = "gaussian"
    debug_frame: int | None = None

    def files(self) -> list[PathLike]:
        """The files these name (not a camera given as an object, not ``gaussian``)."""
        named = (self.camera, None if self.profile == "gaussian" else self.profile)
        return [f for f in named if isinstance(f, (str, os.PathLike))]


class SourceCache(Protocol):
    """Source grids built before (``occfuse run`` keeps them on disk by content hash)."""

    def load(self, source: Source) -> Grid | None:
        """The grid of ``source`` if it was built before with the same inputs, else None."""

    def store(self, source: Source, grid: Grid) -> None:
        """Keep the grid of ``source``."""


@dataclass
class SensorHealth:
    """What happened to one sensor's readings."""

    messages: int = 0
    readings: ReadingStats = field(default_factory=ReadingStats)
    pose_gap: int = 0
    blind: int = 0  # readings of blind scans (see LaserModel.blind_fraction), not integrated
    blind_scans: int = 0
    no_width: int = 0  # sonar readings whose field_of_view is unusable (0, NaN, >= 180 deg)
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
        if self.readings.outside:
            d["outside"] = self.readings.outside
        if self.no_width:
            d["no_field_of_view"] = self.no_width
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


def grid_spec_for(track: Track, conf: GridSection) -> GridSpec:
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
    # (a tolerance on both ends: poses a rounding error off a cell edge give the same grid)
    origin = np.round(np.floor(lo / res + 1e-9) * res, 9)  # 9 decimals: no 0.150000000000002
    shape = np.ceil((hi - origin) / res - 1e-9).astype(int)
    if int(shape[0]) * int(shape[1]) > 400_000_000:
        raise UsageError(
            f"the grid would have {int(shape[0]) * int(shape[1])} cells",
            hint="set grid.origin and grid.size, or a coarser grid.resolution",
        )
    return GridSpec((float(origin[0]), float(origin[1])), res, (int(shape[1]), int(shape[0])))


def _span(values: np.ndarray) -> str:
    return f"{float(values.min()):.4g}..{float(values.max()):.4g}"


def check_sensors(sensors: Sequence[str], filter_sonar: bool, camera: CameraInputs | None) -> None:
    """Refuse unknown sensors, none, the camera without a camera file, filtering without sonar."""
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


def build_grid(
    log_path: PathLike,
    sensors: Iterable[str],
    config: BuildConfig | None = None,
    filter_sonar: bool = False,
    salvage: bool = False,
    progress: Callable[[float], None] | None = None,
    camera: CameraInputs | None = None,
) -> BuildResult:
    """Build one occupancy grid of ``sensors`` (laser, sonar, camera) from a log.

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
    camera
        With ``camera`` among the sensors: the camera file and colour profile.
    """
    source = Source(tuple(dict.fromkeys(sensors)), filter_sonar)
    check_sensors(source.sensors, filter_sonar, camera)
    return build_sources(log_path, [source], config, salvage, progress, camera)[source.name]


def build_sources(
    log_path: PathLike,
    sources: Sequence[Source],
    config: BuildConfig | None = None,
    salvage: bool = False,
    progress: Callable[[float], None] | None = None,
    camera: CameraInputs | None = None,
    cache: SourceCache | None = None,
) -> dict[str, BuildResult]:
    """Build the grids of several sources of one log in one pass over its sensor messages.

    Each source's grid is the grid :func:`build_grid` gives for its sensors (bit for bit): the
    poses, mounts and grid extent are read once, every scan is cast once into each grid that
    holds the laser, and the laser map that filters the sonar is the laser source's own grid
    when there is one. Sources found in ``cache`` are not built again (their health is the one
    recorded in their provenance).
    """
    config = config or BuildConfig()
    results: dict[str, BuildResult] = {}
    todo: list[Source] = []
    for src in sources:
        cached = cache.load(src) if cache is not None else None
        if cached is not None:
            results[src.name] = BuildResult(cached, _recorded_health(cached), config)
        else:
            todo.append(src)
    if todo:
        built = _Build(log_path, todo, config, salvage, camera).run(progress)
        for src in todo:
            if cache is not None:
                cache.store(src, built[src.name].grid)
        results.update(built)
    return {src.name: results[src.name] for src in sources}


class _Recorded(dict[str, Any]):
    """A health recorded in a grid's provenance; ``as_dict`` gives it back as it was."""

    def as_dict(self) -> dict[str, Any]:
        return dict(self)


def _named(name: str, topic: str | None) -> str:
    """A sensor as messages name it: ``laser (/scan)``."""
    return f"{name} ({topic})" if topic else name


def _silence(name: str, h: Any, topic: str | None) -> str | None:
    """Why sensor ``name`` put nothing into its grid, or None if it put something.

    ``h`` is its :class:`SensorHealth`, or the camera's ``CameraHealth``.
    """
    on = _named(name, topic)
    if not isinstance(h, SensorHealth):
        if h.used:
            return None
        return (
            f"no {on} image was used ({h.messages} messages: {h.pose_gap} without pose, "
            f"{h.overexposed} overexposed, {h.underexposed} underexposed, {h.skipped} skipped)"
        )
    if h.readings.used or h.readings.max_range:
        return None
    why = [f"{h.pose_gap} without pose", f"{h.readings.invalid} invalid"]
    if h.no_width:
        why.append(
            f"{h.no_width} of them with no usable field_of_view: give sonar.model.beam_width_deg"
        )
    if h.blind_scans:
        why.insert(0, f"{h.blind_scans} scans blind (every beam at max range or invalid)")
    return f"no {on} reading was used ({h.messages} messages: {', '.join(why)})"


POSE_GAP_WARN = 0.25  # a sensor losing more than this share of its readings for want of a pose
OUTSIDE_WARN = 0.25  # ... or more than this share of its hits beyond the grid


def _check_evidence(
    log_path: PathLike,
    health: dict[str, SensorHealth],
    camera: Any,
    topics: dict[str, str | None],
) -> None:
    """A sensor that gave nothing is worth a warning; a grid no sensor gave anything to, an error.

    Raises
    ------
    LogFormatError
        None of the grid's sensors put a reading into it: it would hold nothing (but the
        robot's footprint).
    """
    sensors: dict[str, Any] = dict(health)
    if camera is not None:
        sensors["camera"] = camera
    silent = {n: s for n in sensors if (s := _silence(n, sensors[n], topics.get(n))) is not None}
    if silent and len(silent) == len(sensors):
        raise LogFormatError(
            "; ".join(silent.values()) + ": the grid would hold nothing",
            log_path,
            "check the topic and the poses' time span with occfuse info, and the sensor's "
            "range limits",
        )
    for why in silent.values():
        log.warning("%s: %s; the grid holds the other sensors' readings only", log_path, why)
    for name, h in sensors.items():
        if name in silent:
            continue
        on = _named(name, topics.get(name))
        if isinstance(h, SensorHealth) and h.readings.outside > OUTSIDE_WARN * h.readings.used:
            log.warning(
                "%s: %d of %d %s hits lie beyond the grid (only their beams up to its edge are "
                "mapped); set grid.extent_range (the grid spans the poses plus it), or "
                "grid.origin and grid.size",
                log_path, h.readings.outside, h.readings.used, on,
            )  # fmt: skip
        total = int(h.as_dict()["readings"]) if isinstance(h, SensorHealth) else int(h.messages)
        if total and h.pose_gap > POSE_GAP_WARN * total:
            log.warning(
                "%s: %d of %d %s readings (%.0f %%) have no pose within poses.max_gap of their "
                "stamp and were skipped; check the pose source with occfuse info (a sparse "
                "pose topic? try --pose-source tf)",
                log_path,
                h.pose_gap,
                total,
                on,
                100.0 * h.pose_gap / total,
            )


def _recorded_health(grid: Grid) -> dict[str, Any]:
    return {k: _Recorded(v) for k, v in (grid.meta.get("health") or {}).items()}


def build_grid_to_files(
    log_path: PathLike,
    sensors: Iterable[str],
    outputs: GridOutputs,
    config_path: PathLike | None = None,
    filter_sonar: bool = False,
    resolution: float | None = None,
    salvage: bool = False,
    progress: Callable[[float], None] | None = None,
    camera: CameraInputs | None = None,
    debug_dir: PathLike | None = None,
    pose_options: dict[str, str | None] | None = None,
) -> BuildResult:
    """``occfuse build-grid``: build the grid of ``sensors`` from ``log_path`` and write it.

    Every output is checked before any work; with ``debug_dir`` (and a camera) the paper's
    Figs. 3-7 of frame ``camera.debug_frame`` are written there too. ``pose_options``
    (``source``, ``fixed_frame``, ``base_frame``) override the config's ``poses`` section.
    """
    outputs.check([log_path, config_path, *(camera.files() if camera else [])])
    config = with_poses(load_build_config(config_path), **(pose_options or {}))
    if resolution is not None:
        config = dataclasses.replace(
            config, grid=dataclasses.replace(config.grid, resolution=resolution)
        )
    if debug_dir is not None:
        Path(debug_dir).mkdir(parents=True, exist_ok=True)
    result = build_grid(log_path, sensors, config, filter_sonar, salvage, progress, camera)
    outputs.write(result.grid)
    if debug_dir is not None and result.debug_images:
        from occfuse.stages.camera import write_debug_images

        write_debug_images(debug_dir, result.debug_images)
    return result


def msg_stamp(msg: Any) -> int:
    """A message's stamp (ns), 0 when it has none."""
    return int(getattr(msg, "stamp_ns", 0))


@dataclass
class _Layer:
    """One source's grid being built and its sensors' health."""

    source: Source
    out: LogOddsMap
    health: dict[str, SensorHealth]
    topics: dict[str, str | None]


def _names(topics: tuple[str, ...]) -> str | None:
    """Topics as one text for messages and meta (``/scan_front, /scan_rear``)."""
    return ", ".join(topics) or None


class _Build:
    """Builds the grids of several sources of one log as its messages stream by."""

    def __init__(
        self,
        log_path: PathLike,
        sources: Sequence[Source],
        config: BuildConfig,
        salvage: bool,
        camera: CameraInputs | None,
    ) -> None:
        for src in sources:
            check_sensors(src.sensors, src.filter_sonar, camera)
        if sum("camera" in s.sensors for s in sources) > 1:
            raise UsageError("the camera can go into one grid of a build only")
        self.log_path, self.sources, self.config, self.salvage = log_path, sources, config, salvage
        self.camera = camera
        self.reader = reader = LogReader(log_path, salvage=salvage)
        need_laser = any("laser" in s.sensors or s.filter_sonar for s in sources)
        need_sonar = any("sonar" in s.sensors for s in sources)
        poses = load_poses(reader, config.poses)
        self.pose_source = poses.source
        self.laser_topics = reader.select_topics("laser", config.laser.topic) if need_laser else ()
        self.sonar_topics = reader.select_topics("sonar", config.sonar.topic) if need_sonar else ()
        if config.laser.mount and len(self.laser_topics) > 1:
            raise UsageError(
                f"laser.mount is one mount, for {len(self.laser_topics)} laser topics "
                f"({', '.join(self.laser_topics)})",
                reader.path,
                "leave the mounts to TF, or give laser.topic the one laser to map",
            )
        for kind, chosen in (("laser", self.laser_topics), ("sonar", self.sonar_topics)):
            others = [
                t for t, info in reader.topics().items() if info.kind == kind and t not in chosen
            ]
            if chosen and others:
                log.warning(
                    "%s: %s topic(s) %s not mapped (give %s.topic a list to map them too)",
                    reader.path, kind, ", ".join(others), kind,
                )  # fmt: skip
        self.track = poses.track
        base = poses.source.base_frame
        laser_mounts = {"*": config.laser.mount} if config.laser.mount else {}
        self.mounts = {
            "laser": Mounts(poses.tree, base, laser_mounts, reader.path),
            "sonar": Mounts(poses.tree, base, dict(config.sonar.mounts), reader.path),
        }
        try:
            self.spec = grid_spec_for(self.track, config.grid)
        except (UsageError, GridError) as err:  # poses far out, or a grid too large: the log's
            raise type(err)(
                f"{err.what} (the poses span x {_span(self.track.xy[:, 0])}, "
                f"y {_span(self.track.xy[:, 1])} m)",
                reader.path,
                err.hint or "check the poses (occfuse info), or set grid.origin and grid.size",
            ) from err
        clamp = (config.mapping.clamp_min, config.mapping.clamp_max)
        self.layers = []
        for src in sources:
            topics: dict[str, str | None] = {
                "pose": poses.source.topic,
                "laser": _names(self.laser_topics)
                if "laser" in src.sensors or src.filter_sonar
                else None,
                "sonar": _names(self.sonar_topics) if "sonar" in src.sensors else None,
            }
            health = {s: SensorHealth() for s in src.sensors if s in RANGE_SENSORS}
            self.layers.append(_Layer(src, LogOddsMap(self.spec, *clamp), health, topics))
        self.laser_layers = [ly for ly in self.layers if "laser" in ly.source.sensors]
        self.sonar_layers = [ly for ly in self.layers if "sonar" in ly.source.sensors]
        # the laser map that filters the sonar: the laser source's grid, or one of its own
        self.filter_map: LogOddsMap | None = None
        if any(ly.source.filter_sonar for ly in self.layers):
            alone = [ly for ly in self.layers if ly.source.sensors == ("laser",)]
            self.filter_map = alone[0].out if alone else LogOddsMap(self.spec, *clamp)
        # a filter map of its own (no laser grid to share) takes every scan besides the grids
        shared = any(ly.out is self.filter_map for ly in self.laser_layers)
        self.own_filter_map = None if shared else self.filter_map
        self.max_gap = int(config.poses.max_gap * 1e9)
        # per laser topic: the last stamp, the scans and the repeats of the stamp before
        self.scan_stamps: dict[str, tuple[int, int, int]] = {}
        self.scan_frames: dict[str, str] = {}  # each laser topic's frame (its first scan's)
        self.ring: list[RangeReading] = []

    def run(self, progress: Callable[[float], None] | None) -> dict[str, BuildResult]:
        reader, track = self.reader, self.track
        wanted = [*self.laser_topics, *self.sonar_topics]
        cam = cam_layer = None
        if self.camera is not None and any("camera" in ly.source.sensors for ly in self.layers):
            from occfuse.stages.camera import integrate_camera

            cam_layer = next(ly for ly in self.layers if "camera" in ly.source.sensors)
            cam = integrate_camera(
                reader,
                track,
                cam_layer.out,
                self.camera.camera,
                self.camera.profile,
                self.config.camera,
                self.max_gap,
            )
            cam.debug_index = self.camera.debug_frame
            cam_layer.topics["camera"] = str(cam.topic)
            wanted.append(str(cam.topic))
        t_start, t_end = int(track.stamps_ns[0]), int(track.stamps_ns[-1])
        last_stamp = 0  # the last reading's stamp: the grid's time (meta stamp_ns)
        for i, (topic, msg) in enumerate(reader.read(wanted)):
            last_stamp = max(last_stamp, msg_stamp(msg))
            if topic in self.laser_topics and isinstance(msg, LaserScan):
                self.scan(msg, topic)
            elif topic in self.sonar_topics and isinstance(msg, RangeReading):
                self.sonar(msg)
            elif cam is not None and topic == cam.topic and isinstance(msg, Image):
                cam.image(msg)
            if progress is not None and i % 200 == 0 and t_end > t_start:
                progress(min(max((msg_stamp(msg) - t_start) / (t_end - t_start), 0.0), 1.0))
        self.flush()
        by_frame: dict[str, list[str]] = {}
        for topic, frame in self.scan_frames.items():
            by_frame.setdefault(frame, []).append(topic)
        for frame, same in by_frame.items():
            if len(same) > 1:  # /scan_raw beside /scan_filtered: one laser's evidence twice
                log.warning(
                    "%s: laser topics %s come from one frame (%s): the same laser twice (raw and "
                    "filtered?); its evidence counts twice; give laser.topic the one to map",
                    self.log_path, ", ".join(same), frame,
                )  # fmt: skip
        for topic, (_, scans, repeats) in self.scan_stamps.items():
            if repeats:  # one pose for many scans: the map shrinks to that pose's view
                log.warning(
                    "%s: %d of %d laser scans on %s repeat the stamp of the scan before (a "
                    "driver stamping every scan alike?); they are all placed at that stamp's pose",
                    self.log_path, repeats, scans, topic,
                )  # fmt: skip
        for ly in self.layers:
            cam_health = cam.health if cam is not None and ly is cam_layer else None
            _check_evidence(self.log_path, ly.health, cam_health, ly.topics)
        if self.config.footprint.enabled:  # the robot was where it drove: free under its disc
            r0, c0, mask = footprint_window(self.spec, track.xy, self.config.footprint.radius)
            for ly in self.layers:
                clear_footprint(ly.out, mask, r0, c0)
        inputs = [{"path": str(self.log_path), "sha256": file_sha256(self.log_path)}]
        results = {}
        for ly in self.layers:
            src = ly.source
            meta: dict[str, Any] = {
                "occfuse_version": __version__,
                "stage": "build-grid",
                "sensors": list(src.sensors),
                "method": "one-grid-filtered" if src.filter_sonar else "one-grid",
                "filter_sonar_with_laser": src.filter_sonar,
                "topics": ly.topics,
                "poses": self.pose_source.as_dict(),
                "config": to_dict(self.config),
                "inputs": inputs,
                "health": {k: v.as_dict() for k, v in ly.health.items()},
                "stamp_ns": last_stamp,
            }
            health: dict[str, Any] = dict(ly.health)
            debug: dict[str, np.ndarray] = {}
            if cam is not None and ly is cam_layer:
                assert self.camera is not None
                meta["health"]["camera"] = cam.health.as_dict()
                meta["camera"] = {
                    "camera": str(self.camera.camera),
                    "profile": str(self.camera.profile),
                }
                health["camera"] = cam.health
                if cam.debug is not None:
                    from occfuse.stages.camera import debug_images

                    debug = debug_images(cam.pipeline, *cam.debug)
            if self.salvage:
                meta["salvage"] = reader.salvage_report.summary()
            results[src.name] = BuildResult(ly.out.to_grid(meta), health, self.config, debug)
        return results

    def scan(self, scan: LaserScan, topic: str) -> None:
        self.scan_frames.setdefault(topic, scan.frame_id)
        last, n, repeats = self.scan_stamps.get(topic, (-1, 0, 0))
        self.scan_stamps[topic] = (scan.stamp_ns, n + 1, repeats + (scan.stamp_ns == last))
        pose = self.track.pose_at(scan.stamp_ns, self.max_gap)
        for ly in self.laser_layers:
            ly.health["laser"].messages += 1
        if pose is None:
            for ly in self.laser_layers:
                ly.health["laser"].pose_gap += scan.ranges.shape[0]
            return
        model = self.config.laser.model
        if is_blind(scan.ranges, scan.range_min, scan.range_max, model):
            for ly in self.laser_layers:
                ly.health["laser"].blind_scans += 1
                ly.health["laser"].blind += scan.ranges.shape[0]
            return
        laser = self.mounts["laser"]
        mount = laser.get(scan.frame_id, "laser")
        if scan.origin != (0.0, 0.0, 0.0):  # a scan placed in its frame (Foxglove's pose)
            if not all(math.isfinite(v) for v in scan.origin):  # a corrupt pose: no beam
                for ly in self.laser_layers:
                    ly.health["laser"].readings.invalid += scan.ranges.shape[0]
                return
            mount = compose_one(mount, scan.origin)
        args = (
            compose_one(pose, mount),
            -scan.angles if laser.mirrored(scan.frame_id) else scan.angles,
            scan.ranges,
            scan.range_min,
            scan.range_max,
            model,
        )
        for ly in self.laser_layers:
            ly.health["laser"].readings.add(integrate_scan(ly.out, *args))
        if self.filter_map is not None and all(
            ly.out is not self.filter_map for ly in self.laser_layers
        ):
            integrate_scan(self.filter_map, *args)

    def sonar(self, reading: RangeReading) -> None:
        if self.ring and self.ring[0].stamp_ns != reading.stamp_ns:
            self.flush()
        self.ring.append(reading)

    def flush(self) -> None:
        ring, self.ring = self.ring, []
        if not ring:
            return
        healths = [ly.health["sonar"] for ly in self.sonar_layers]
        for h in healths:
            h.messages += len(ring)
        stamps = np.array([r.stamp_ns for r in ring])
        robot, ok = self.track.lookup(stamps, self.max_gap)
        for h in healths:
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
        if model.beam_width_deg is None:
            with np.errstate(invalid="ignore"):
                no_width = int(np.count_nonzero(~((fov > 0) & (fov < math.pi))))
            for h in healths:
                h.no_width += no_width
        everything = np.ones(len(ring), bool)
        filtered: tuple[np.ndarray, np.ndarray, dict[str, int]] | None = None
        for ly in self.sonar_layers:
            h = ly.health["sonar"]
            use = mark = everything
            if ly.source.filter_sonar:
                if filtered is None:
                    filtered = self._filter(poses, ranges, fov, rmin, rmax)
                use, mark, counts = filtered
                for name, n in counts.items():
                    h.filter[name] = h.filter.get(name, 0) + n
            sel = (poses[use], ranges[use], fov[use], rmin[use], rmax[use])  # surfaces: see sonar
            stats = integrate_readings(ly.out, *sel, model, mark[use], len(ly.source.sensors) > 1)
            h.readings.add(stats)
            if ly.source.filter_sonar:
                h.filter["removed"] = h.filter.get("removed", 0) + int((~use).sum())

    def _filter(
        self,
        poses: np.ndarray,
        ranges: np.ndarray,
        fov: np.ndarray,
        rmin: np.ndarray,
        rmax: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
        """Which readings to use and which to mark occupied, and the filter's decision counts."""
        assert self.filter_map is not None
        model, params = self.config.sonar.model, self.config.filter
        echo, maxr = classify_ranges(ranges, rmin, rmax, model.max_range_margin)
        use = np.ones(ranges.shape, bool)
        mark = np.ones(ranges.shape, bool)
        counts: dict[str, int] = {}
        width = fov
        if model.beam_width_deg is not None:
            width = np.full(fov.shape, math.radians(model.beam_width_deg))
        lmap = self.filter_map
        # readings of corrupt geometry are left to integrate_readings, which counts them invalid
        pick = np.flatnonzero((echo | maxr) & sane_geometry(poses, width))
        decided = classify_readings(
            lmap.logodds,
            lmap.spec,
            poses[pick],
            ranges[pick],
            width[pick],
            rmin[pick],
            rmax[pick],
            maxr[pick],
            params,
        )
        kinds, first, n = np.unique(decided, return_index=True, return_counts=True)
        for i in np.argsort(first):  # (the decisions in the order the readings first made them)
            if kinds[i] != REMOVE:
                counts[DECISIONS[int(kinds[i])]] = int(n[i])
        use[pick] = decided != REMOVE
        mark[pick] = decided != FREE_ONLY
        return use, mark, counts
