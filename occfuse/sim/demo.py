"""A small demonstration log: one rectangular room with a box, driven around in a circle.

This is the log shipped as ``sample_logs/demo.mcap`` so that ``occfuse info`` and the readers
have real data before the full simulator exists. Laser and sonar ranges are exact ray casts
against the room's wall segments plus Gaussian noise; images are synthetic JPEGs. Everything is
deterministic for a given seed.
"""

from __future__ import annotations

import math
import os

import cv2
import numpy as np

from occfuse.io.log_writer import LogWriter, yaw_quaternion
from occfuse.types import CameraInfo, Image, LaserScan, PoseStamped, RangeReading, Transform

#: Wall segments (x0, y0, x1, y1) in metres: a 6 x 4 m room and a 0.6 x 0.6 m box.
ROOM = np.array(
    [
        [0, 0, 6, 0], [6, 0, 6, 4], [6, 4, 0, 4], [0, 4, 0, 0],
        [4.0, 2.8, 4.6, 2.8], [4.6, 2.8, 4.6, 3.4], [4.6, 3.4, 4.0, 3.4], [4.0, 3.4, 4.0, 2.8],
    ],
    dtype=float,
)

LASER_MOUNT = (0.15, 0.0, 0.3)
SONAR_ANGLES = np.deg2rad(np.arange(16) * 22.5)
SONAR_RADIUS = 0.2


def raycast(
    origins: np.ndarray, angles: np.ndarray, segments: np.ndarray, max_range: float
) -> np.ndarray:
    """Distance along each ray to the nearest segment (``inf`` beyond ``max_range``).

    ``origins`` (n, 2), ``angles`` (n,), ``segments`` (m, 4); returns (n,) float64.
    """
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)[:, None, :]
    p = segments[None, :, :2]
    e = segments[None, :, 2:] - p
    o = origins[:, None, :]
    denom = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    w = p - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / denom
        s = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / denom
    ok = (np.abs(denom) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
    t = np.where(ok, t, np.inf).min(axis=1)
    return np.where(t <= max_range, t, np.inf)


def _trajectory(n: int) -> np.ndarray:
    """Poses (x, y, yaw) on a 1.2 m circle around the room's centre, counter-clockwise."""
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    x = 2.5 + 1.2 * np.cos(a)
    y = 2.0 + 1.2 * np.sin(a)
    return np.stack([x, y, a + math.pi / 2.0], axis=1)


def _image(rng: np.random.Generator, k: int) -> bytes:
    h, w = 120, 160
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = 90 + (xx * 0.3).astype(np.uint8)
    img[..., 1] = 110 + (yy * 0.5).astype(np.uint8)
    img[..., 2] = (140 + 20 * math.sin(k / 3.0)) + 0 * xx
    img[: h // 2] = (200, 200, 190)
    img = np.clip(img + rng.normal(0, 4, img.shape), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 80])
    assert ok
    return buf.tobytes()


def write_demo_log(path: str | os.PathLike[str], seed: int = 0, duration_s: float = 20.0,
                   overwrite: bool = False) -> None:
    """Write the demonstration log to ``path`` (laser 10 Hz, sonar ring 5 Hz, camera 2 Hz)."""
    rng = np.random.default_rng(seed)
    t0 = 1_700_000_000 * 10**9
    n_pose = int(duration_s * 20)
    poses = _trajectory(n_pose)
    step = 50_000_000  # 20 Hz poses
    beams = np.deg2rad(np.arange(-90.0, 90.5, 1.0))
    with LogWriter(path, overwrite=overwrite, chunk_size=256 * 1024) as w:
        mounts = [Transform(t0, "base_link", "laser", LASER_MOUNT, yaw_quaternion(0.0), True),
                  Transform(t0, "base_link", "camera", (0.1, 0.0, 0.8), yaw_quaternion(0.0), True)]
        mounts += [
            Transform(t0, "base_link", f"sonar_{k}",
                      (SONAR_RADIUS * math.cos(a), SONAR_RADIUS * math.sin(a), 0.2),
                      yaw_quaternion(float(a)), True)
            for k, a in enumerate(SONAR_ANGLES)
        ]
        w.write_transforms("/tf_static", mounts, t0)
        k_mat = np.array([[130.0, 0, 80], [0, 130.0, 60], [0, 0, 1]])
        for i, (x, y, yaw) in enumerate(poses):
            t = t0 + i * step
            pose = PoseStamped(t, "map", (float(x), float(y), 0.0), yaw_quaternion(float(yaw)))
            w.write_pose("/pose", pose)
            w.write_odometry("/odom", PoseStamped(
                t, "odom", (float(x), float(y), 0.0), yaw_quaternion(float(yaw)), "base_link"))
            c, s = math.cos(yaw), math.sin(yaw)
            if i % 2 == 0:
                org = np.array([[x + c * LASER_MOUNT[0], y + s * LASER_MOUNT[0]]])
                r = raycast(np.repeat(org, beams.size, 0), beams + yaw, ROOM, 8.0)
                r = np.where(np.isfinite(r), r + rng.normal(0, 0.01, r.shape), np.inf)
                w.write_scan("/scan", LaserScan(t, "laser", float(beams[0]), math.radians(1.0),
                                                0.05, 8.0, r.astype(np.float32)))
            if i % 4 == 1:
                ang = SONAR_ANGLES + yaw
                org = np.stack([x + SONAR_RADIUS * np.cos(ang), y + SONAR_RADIUS * np.sin(ang)], 1)
                r = raycast(org, ang, ROOM, 10.7)
                r = np.where(np.isfinite(r), r * (1 + rng.normal(0, 0.01, r.shape)), 10.7)
                for k in range(SONAR_ANGLES.size):
                    w.write_range("/sonar", RangeReading(t + k * 1000, f"sonar_{k}", float(r[k]),
                                                         0.15, 10.7, math.radians(25.0)))
            if i % 10 == 3:
                w.write_image("/camera/image/compressed",
                              Image(t, "camera", "jpeg", _image(rng, i)))
                w.write_camera_info("/camera/camera_info",
                                    CameraInfo(t, "camera", 160, 120, "plumb_bob", np.zeros(5),
                                               k_mat))
