"""Planar frames: SE(2) composition and lookups of static transforms.

A pose or mounting is ``(x, y, yaw)``: metres and radians, yaw counter-clockwise from +x. A
sensor mounted at ``m`` on a robot at pose ``r`` is at ``r ∘ m`` in the world.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from occfuse.types import Transform

Pose = tuple[float, float, float]


def compose(robot: np.ndarray, mount: Pose | np.ndarray) -> np.ndarray:
    """Sensor poses (n, 3) in the world from robot poses (n, 3) and a mounting (x, y, yaw):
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


def compose_one(robot: Pose, mount: Pose | np.ndarray) -> Pose:
    """:func:`compose` for one robot pose and one mounting, in plain floats."""
    mx, my, myaw = (float(v) for v in np.asarray(mount, float).reshape(3))
    c, s = math.cos(robot[2]), math.sin(robot[2])
    return robot[0] + c * mx - s * my, robot[1] + s * mx + c * my, robot[2] + myaw


def static_transforms(batches: Iterable[Iterable[Transform]]) -> dict[str, Transform]:
    """The static transforms among ``batches`` (TF messages) by child frame; the last wins."""
    found: dict[str, Transform] = {}
    for transforms in batches:
        for tr in transforms:
            if tr.static:
                found[tr.child] = tr
    return found


def is_finite(tr: Transform) -> bool:
    """Whether a transform's translation and rotation are all finite numbers."""
    return all(math.isfinite(v) for v in (*tr.translation, *tr.rotation))


def mount_2d(tr: Transform) -> Pose:
    """A static transform as a planar mounting (x, y, yaw) on its parent."""
    p = tr.to_2d()
    return (p.x, p.y, p.yaw)


def static_of(static: Mapping[str, Transform], frame: str) -> Transform | None:
    """The static transform whose child is ``frame``, if any."""
    return static.get(frame)
