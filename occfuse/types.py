"""Small frozen value types shared by all layers.

Time is integer nanoseconds; lengths are metres, angles radians, frames REP-103. Arrays are
documented with shape, dtype and unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position (m) and yaw (rad, counter-clockwise from +x) in ``map``."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class PoseStamped:
    """A 3-D pose at a time, as read from a pose, odometry or transform message.

    ``position`` is (x, y, z) in metres; ``orientation`` the quaternion (x, y, z, w).
    """

    stamp_ns: int
    frame_id: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    child_frame_id: str = ""

    def to_2d(self) -> Pose2D:
        """The planar pose: x, y and the yaw of the orientation (NaN for no rotation).

        The quaternion need not be of unit length (a hand-written ``(0, 0, 1, 1)`` is 90
        degrees): the yaw is that of the normalised one, as tf2 normalises. A zero or
        non-finite quaternion is no rotation at all: its yaw is NaN, so the pose is skipped as
        a corrupt one (ROS 1's default ``(0, 0, 0, 0)`` is not "yaw 0").
        """
        return Pose2D(self.position[0], self.position[1], quaternion_yaw(self.orientation))


def frame_name(frame_id: str) -> str:
    """A frame id as tf2 names it: one leading ``/`` dropped (``/base_link`` is ``base_link``;
    tf1-era logs and many public data sets carry the slash)."""
    return frame_id[1:] if frame_id.startswith("/") else frame_id


def quaternion_yaw(q: tuple[float, float, float, float]) -> float:
    """The yaw (heading of the x axis) of the rotation ``q`` = (x, y, z, w), any length > 0.

    ``atan2(2 (wz + xy), w² + x² - y² - z²)`` is the same for ``q`` and ``k q``; it is NaN for a
    zero, tiny or non-finite ``q``.
    """
    qx, qy, qz, qw = q
    n2 = qx * qx + qy * qy + qz * qz + qw * qw
    if not math.isfinite(n2) or n2 < 1e-12:
        return math.nan
    return math.atan2(2.0 * (qw * qz + qx * qy), qw * qw + qx * qx - qy * qy - qz * qz)


@dataclass(frozen=True)
class Transform:
    """A transform from ``parent`` to ``child`` (child pose in parent frame) at a time."""

    stamp_ns: int
    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]
    static: bool = False

    def to_2d(self) -> Pose2D:
        """The planar part: x, y and yaw of the rotation."""
        return PoseStamped(self.stamp_ns, self.parent, self.translation, self.rotation).to_2d()


@dataclass(frozen=True, eq=False)
class LaserScan:
    """One planar laser scan.

    ``ranges`` is float32, shape (n,), metres; ``inf`` and ``nan`` are kept as the sensor gave
    them (the sensor model decides what they mean). Beam ``i`` points at
    ``angle_min + i * angle_increment`` in the sensor frame.
    """

    stamp_ns: int
    frame_id: str
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray = field(repr=False)
    intensities: np.ndarray | None = field(default=None, repr=False)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the scan's x, y, yaw in frame_id

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the sensor frame, float64, shape (n,), radians."""
        with np.errstate(invalid="ignore", over="ignore"):  # a corrupt scan: NaN angles
            return self.angle_min + self.angle_increment * np.arange(self.ranges.shape[0])


RADIATION_ULTRASOUND = 0
RADIATION_INFRARED = 1


@dataclass(frozen=True)
class RangeReading:
    """One range reading of a single-beam sensor (a sonar transducer), ``sensor_msgs/Range``.

    ``range_m`` may be ``inf`` (nothing seen) or ``nan`` as the sensor gave it.
    """

    stamp_ns: int
    frame_id: str
    range_m: float
    min_range: float
    max_range: float
    field_of_view: float
    radiation_type: int = RADIATION_ULTRASOUND


@dataclass(frozen=True, eq=False)
class Image:
    """A camera image, decoded lazily to BGR uint8.

    ``encoding`` is ``jpeg``/``png`` for compressed images, or the raw encoding (``rgb8``,
    ``bgr8``, ``mono8``, ...) with ``width``, ``height`` and ``step`` for raw ones.
    """

    stamp_ns: int
    frame_id: str
    encoding: str
    data: bytes = field(repr=False)
    width: int = 0
    height: int = 0
    step: int = 0
    big_endian: bool = False  # a raw 16-bit image's byte order (sensor_msgs/Image is_bigendian)

    @cached_property
    def bgr(self) -> np.ndarray:
        """The image as BGR uint8, shape (height, width, 3); decoded on first access."""
        from occfuse.imaging import decode_image  # local: cv2 loads on first use

        return decode_image(self)


@dataclass(frozen=True, eq=False)
class CameraInfo:
    """Camera intrinsics, ``sensor_msgs/CameraInfo``: ``k`` 3x3, ``d`` distortion coefficients."""

    stamp_ns: int
    frame_id: str
    width: int
    height: int
    distortion_model: str
    d: np.ndarray
    k: np.ndarray
    p: np.ndarray | None = None
