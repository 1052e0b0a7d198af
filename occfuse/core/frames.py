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


Quaternion = tuple[float, float, float, float]  # x, y, z, w


def quat_multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    """The rotation ``a`` then ``b`` in ``a``'s frame (Hamilton product ``a * b``)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_rotate(q: Quaternion, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``v`` rotated by the unit quaternion ``q``."""
    x, y, z, w = q
    vx, vy, vz = v
    # t = 2 q_vec x v; v' = v + w t + q_vec x t
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def static_chain_3d(
    static: Mapping[str, Transform], base: str, frame: str
) -> tuple[tuple[float, float, float], Quaternion] | None:
    """The 3-D pose (translation, rotation) of ``frame`` in ``base`` along static transforms,
    when ``frame`` hangs below ``base`` (None otherwise)."""
    chain: list[Transform] = []
    f = frame
    while f != base:
        tr = static.get(f)
        if tr is None or len(chain) > 64:
            return None
        chain.append(tr)
        f = tr.parent
    t: tuple[float, float, float] = (0.0, 0.0, 0.0)
    q: Quaternion = (0.0, 0.0, 0.0, 1.0)
    for tr in reversed(chain):  # from base down to the frame
        dx, dy, dz = quat_rotate(q, tr.translation)
        t = (t[0] + dx, t[1] + dy, t[2] + dz)
        q = quat_multiply(q, tr.rotation)
    return t, q
