"""What ``build-grid`` can be told: grid extent, poses, mapping, sensor topics, mounts, models.

A config file (YAML) overrides only what it names; :func:`load_build_config` reads one.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any, Literal

from occfuse.config import load_yaml, parse_section
from occfuse.core.sensors.camera.model import CameraRangeModel
from occfuse.core.sensors.camera.visibility import VisibilityParams
from occfuse.core.sensors.footprint import FootprintParams
from occfuse.core.sensors.laser import LaserModel
from occfuse.core.sensors.sonar import SonarModel
from occfuse.core.sensors.sonar_filter import SonarFilter
from occfuse.types import frame_name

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
class MountSection:
    """A sensor mounting on ``base_link`` (x, y in m, yaw in rad)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class PoseSection:
    """Where the robot's poses come from.

    ``source``: ``topic`` (a PoseStamped-like topic: ``topic``, default ``/pose`` if present,
    else the first), ``tf`` (the TF chain ``fixed_frame`` -> ``base_frame``), ``odom`` (a
    nav_msgs/Odometry topic: plain odometry, it drifts), ``static`` (a stationary sensor at
    ``static``, x/y/yaw in the map), or ``auto``: TF from ``map`` (a localiser's pose, REP
    105), else a pose topic (``/pose``, else the first that is not a command such as
    ``/goal_pose`` or ``/initialpose``), else TF from ``odom``, else an odometry topic (the
    last two with a warning).
    ``base_frame`` (default ``base_link``, or ``base_footprint`` when the log has only that) is
    the frame sensor mounts are looked up from, through the TF tree.
    """

    source: Literal["auto", "topic", "tf", "odom", "static"] = "auto"
    topic: str | None = None
    fixed_frame: str | None = None
    base_frame: str | None = None
    static: MountSection | None = None
    max_gap: float = 0.2  # s: readings farther than this from every pose are skipped

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_gap) and self.max_gap > 0):
            raise ValueError("max_gap must be a positive number of seconds")
        for key in ("fixed_frame", "base_frame"):  # as tf2 names frames: "/map" is "map"
            value = getattr(self, key)
            if isinstance(value, str):
                object.__setattr__(self, key, frame_name(value))


@dataclass(frozen=True)
class LaserSection:
    """The laser: topic, mounting (default: from ``/tf_static``) and model.

    ``topic`` is one name or a list (a front and a rear laser); by default ``/scan`` if the log
    has it, else every laser topic. ``mount`` overrides TF for every laser topic alike.
    """

    topic: str | tuple[str, ...] | None = None
    mount: MountSection | None = None
    model: LaserModel = field(default_factory=LaserModel)


@dataclass(frozen=True)
class SonarSection:
    """The sonar: topic, mountings per frame id (default: from ``/tf_static``) and model.

    ``topic`` is one name or a list (one Range topic per transducer); by default ``/sonar`` if
    the log has it, else every sonar topic.
    """

    topic: str | tuple[str, ...] | None = None
    mounts: dict[str, MountSection] = field(default_factory=dict)
    model: SonarModel = field(default_factory=SonarModel)

    def __post_init__(self) -> None:
        if isinstance(self.mounts, dict):  # frame ids as tf2 names them
            object.__setattr__(self, "mounts", {frame_name(k): v for k, v in self.mounts.items()})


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
    # the robot's disc along its trajectory is free (core/sensors/footprint.py)
    footprint: FootprintParams = field(default_factory=FootprintParams)


def load_build_config(path: str | os.PathLike[str] | None) -> BuildConfig:
    """A :class:`BuildConfig` from a YAML file (all defaults without one)."""
    if path is None:
        return BuildConfig()
    return parse_section(BuildConfig, load_yaml(path), "", str(path))


def with_poses(
    config: BuildConfig,
    source: str | None = None,
    fixed_frame: str | None = None,
    base_frame: str | None = None,
) -> BuildConfig:
    """``config`` with the command line's pose options that were given (not None)."""
    given: dict[str, Any] = {
        k: v
        for k, v in (("source", source), ("fixed_frame", fixed_frame), ("base_frame", base_frame))
        if v is not None
    }
    if not given:
        return config
    return dataclasses.replace(config, poses=dataclasses.replace(config.poses, **given))
