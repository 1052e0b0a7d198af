"""The shipped sample logs show the paper's sensor failure modes, measured on the cells.

Each test reads a committed sample log, places every reading with the logged pose and the
logged static transforms, and checks it against the world geometry it was simulated from.
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml
from rosbags.typesys import Stores, get_typestore

from occfuse.core.poses import PoseTrack
from occfuse.io.logs import LogReader
from occfuse.sim.camera.model import CameraModel
from occfuse.sim.rangers import ray_face_distances
from occfuse.sim.world import faces, load_world
from occfuse.stages.samples import LOGS, ROOT, write_samples

SAMPLES = ROOT / "sample_logs"
WORLDS = ROOT / "configs" / "worlds"


def poses_and_mounts(reader: LogReader) -> tuple[PoseTrack, dict[str, tuple[float, float, float]]]:
    stamps, xyz = [], []
    for _, p in reader.read("/pose"):
        q = p.to_2d()
        stamps.append(p.stamp_ns)
        xyz.append((q.x, q.y, q.yaw))
    arr = np.array(xyz)
    track = PoseTrack.from_arrays(np.array(stamps), arr[:, 0], arr[:, 1], arr[:, 2])
    mounts = {}
    for _, trs in reader.read("/tf_static"):
        for tr in trs:
            q = tr.to_2d()
            mounts[tr.child] = (q.x, q.y, q.yaw)
    return track, mounts


def sensor_pose(robot: np.ndarray, mount: tuple[float, float, float]) -> np.ndarray:
    c, s = math.cos(robot[2]), math.sin(robot[2])
    return np.array(
        [
            robot[0] + c * mount[0] - s * mount[1],
            robot[1] + s * mount[0] + c * mount[1],
            robot[2] + mount[2],
        ]
    )


def box_polygons(name: str) -> list[np.ndarray]:
    w = load_world(WORLDS / f"{name}.yaml")
    return [np.array(o.polygon) for o in w.obstacles if o.name.startswith("low_box")]


def distance_to_polygon(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    a, b = poly, np.roll(poly, -1, axis=0)
    e = b - a
    w = pts[:, None, :] - a[None]
    t = np.clip((w * e).sum(-1) / (e * e).sum(-1), 0, 1)
    d = np.hypot(*(w - t[..., None] * e).transpose(2, 0, 1))
    return d.min(axis=1)


def test_laser_never_hits_the_low_boxes() -> None:
    reader = LogReader(SAMPLES / "low_obstacles.mcap")
    track, mounts = poses_and_mounts(reader)
    boxes = box_polygons("low_obstacles")
    points = []
    for _, scan in reader.read("/scan"):
        p = sensor_pose(track.at(scan.stamp_ns), mounts["laser"])
        ok = np.isfinite(scan.ranges)
        a = scan.angles[ok] + p[2]
        r = scan.ranges[ok]
        points.append(np.stack([p[0] + r * np.cos(a), p[1] + r * np.sin(a)], 1))
    pts = np.concatenate(points)
    assert pts.shape[0] > 50_000
    for poly in boxes:
        assert distance_to_polygon(pts, poly).min() > 0.15  # none near, let alone on, a box
    # and the laser does see the rest of the world: its hits lie on the faces
    f = faces(load_world(WORLDS / "low_obstacles.yaml"))
    tall = f.seg[f.height > 0.3]
    d = np.min([distance_to_polygon(pts, s.reshape(2, 2)) for s in tall], axis=0)
    assert np.quantile(d, 0.99) < 0.04  # 1 cm noise


def test_sonar_sees_the_low_boxes() -> None:
    reader = LogReader(SAMPLES / "low_obstacles.mcap")
    track, mounts = poses_and_mounts(reader)
    boxes = box_polygons("low_obstacles")
    near_box = 0
    for _, rng in reader.read("/sonar"):
        if rng.range_m >= rng.max_range:
            continue
        p = sensor_pose(track.at(rng.stamp_ns), mounts[rng.frame_id])
        end = p[:2] + rng.range_m * np.array([math.cos(p[2]), math.sin(p[2])])
        if min(distance_to_polygon(end[None], b)[0] for b in boxes) < 0.3:
            near_box += 1
    assert near_box > 100


def test_sonar_through_the_doorway_reads_shorter_than_the_free_distance() -> None:
    reader = LogReader(SAMPLES / "doorway.mcap")
    track, mounts = poses_and_mounts(reader)
    world = load_world(WORLDS / "doorway.yaml")
    f = faces(world)
    short = total = 0
    for _, rng in reader.read("/sonar"):
        p = sensor_pose(track.at(rng.stamp_ns), mounts[rng.frame_id])
        # the transducer's axis crosses the wall line y = 4.5 inside the door (x in 2.5..3.5)
        dy = math.sin(p[2])
        if abs(dy) < 0.5 or abs(p[1] - 4.5) < 0.3:
            continue
        t = (4.5 - p[1]) / dy
        if t <= 0:
            continue
        x_cross = p[0] + t * math.cos(p[2])
        if not 2.6 <= x_cross <= 3.4:
            continue
        free = ray_face_distances(p[None, :2], np.array([p[2]]), f.seg)[0].min()
        total += 1
        short += rng.range_m < free - 0.3
    assert total > 100
    assert short / total > 0.3  # the door frame echoes in a large share of the passes


def test_smooth_wall_seen_obliquely_gives_sonar_dropouts() -> None:
    reader = LogReader(SAMPLES / "normal.mcap")
    track, mounts = poses_and_mounts(reader)
    f = faces(load_world(WORLDS / "normal.yaml"))
    walls = f.seg[f.surface == 1]
    dropouts = oblique = 0
    for _, rng in reader.read("/sonar"):
        p = sensor_pose(track.at(rng.stamp_ns), mounts[rng.frame_id])
        t = ray_face_distances(p[None, :2], np.array([p[2]]), walls)[0]
        k = int(np.argmin(t))
        if not np.isfinite(t[k]) or t[k] > 4.0:
            continue
        e = walls[k, 2:] - walls[k, :2]
        incidence = math.degrees(
            math.acos(abs(math.cos(p[2]) * -e[1] + math.sin(p[2]) * e[0]) / math.hypot(*e))
        )
        if incidence > 35.0:  # far beyond the half beam width
            oblique += 1
            dropouts += rng.range_m >= rng.max_range
    assert oblique > 200
    assert dropouts / oblique > 0.3


def test_camera_images_show_the_low_boxes() -> None:
    world = load_world(WORLDS / "low_obstacles.yaml")
    cam = CameraModel(world.sensors.camera)
    reader = LogReader(SAMPLES / "low_obstacles.mcap")
    track, _ = poses_and_mounts(reader)
    boxes = box_polygons("low_obstacles")
    seen = 0
    for _, img in reader.read("/camera/image/compressed"):
        robot = track.at(img.stamp_ns)
        for poly in boxes:
            top = np.array([[*poly.mean(axis=0), 0.15]])  # centre of the box's top
            uv, valid = cam.project(top, robot)
            if not valid[0]:
                continue
            u, v = np.round(uv[0]).astype(int)
            if not (3 <= u < 317 and 3 <= v < 237):
                continue
            patch = img.bgr[v - 2 : v + 3, u - 2 : u + 3].reshape(-1, 3).mean(axis=0)
            b, _, r = patch
            assert r > b + 40, (img.stamp_ns, patch)  # the brown box, not the blue-grey floor
            seen += 1
    assert seen >= 20


#: Tolerances for the floats a regenerated log may differ in on another machine. The
#: simulator's floats pass through LAPACK (the plumb_bob fit's lstsq), BLAS (matrix products),
#: numpy's SIMD transcendentals (sin, cos, exp, arctan2; SVML on AVX-512) and libm, whose last
#: bits differ between CPUs and builds; an actual change of the simulator moves them by far more.
FLOAT64_RTOL, FLOAT_ATOL = 1e-9, 1e-12
FLOAT32_RTOL = 2.0**-23  # one float32 step: a float64 that moved by a bit may round the other way
#: Decoded camera frames: OpenCV's float kernels (blur, remap, scaling) differ between its SIMD
#: paths, moving a few pixels by a few levels (measured with OPENCV_CPU_DISABLE=AVX2,AVX,...:
#: <= 0.23 % of the values off, <= 6 levels, mean 0.004); JPEG then spreads such a change.
PIXEL_MEAN_DIFF, PIXEL_SHARE_OFF = 0.1, 0.01  # mean |diff|; share of values off by more than 2


def assert_close_value(got: Any, want: Any, path: str) -> None:
    """Assert a decoded value equals ``want``: floats to the tolerances above, the rest exactly."""
    if is_dataclass(want) and not isinstance(want, type):
        assert type(got).__name__ == type(want).__name__, f"{path}: {type(got).__name__}"
        for f in fields(want):
            assert_close_value(getattr(got, f.name), getattr(want, f.name), f"{path}.{f.name}")
    elif isinstance(want, np.ndarray):
        assert isinstance(got, np.ndarray) and got.dtype == want.dtype, path
        assert got.shape == want.shape, f"{path}: shape {got.shape}, want {want.shape}"
        if want.dtype.kind == "f":
            rtol = FLOAT32_RTOL if want.dtype == np.float32 else FLOAT64_RTOL
            np.testing.assert_allclose(got, want, rtol=rtol, atol=FLOAT_ATOL, err_msg=path)
        else:
            np.testing.assert_array_equal(got, want, err_msg=path)
    elif isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys(), path
        for k in want:
            assert_close_value(got[k], want[k], f"{path}.{k}")
    elif isinstance(want, list | tuple):
        assert type(got) is type(want) and len(got) == len(want), path
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_close_value(g, w, f"{path}[{i}]")
    elif isinstance(want, float):
        assert isinstance(got, float), f"{path}: {got!r}, want {want!r}"
        single = float(np.float32(want)) == want and float(np.float32(got)) == got
        rtol = FLOAT32_RTOL if single else FLOAT64_RTOL
        assert got == want or math.isclose(got, want, rel_tol=rtol, abs_tol=FLOAT_ATOL), (
            f"{path}: {got!r} != {want!r}"
        )
    else:
        assert type(got) is type(want) and got == want, f"{path}: {got!r} != {want!r}"


def assert_close_pixels(got: np.ndarray, want: np.ndarray, path: str) -> None:
    """Assert two decoded images are the same picture up to OpenCV's SIMD rounding."""
    assert got.shape == want.shape and got.dtype == want.dtype, path
    diff = np.abs(got.astype(np.int16) - want.astype(np.int16))
    assert diff.mean() <= PIXEL_MEAN_DIFF, f"{path}: mean difference {diff.mean():.3f}"
    assert (diff > 2).mean() <= PIXEL_SHARE_OFF, f"{path}: {(diff > 2).mean():.2%} values off"


def assert_same_messages(got: Path, want: Path) -> None:
    """Assert two logs hold the same messages: topics, types and times exactly, the decoded
    values as :func:`assert_close_value` (JPEG frames by their pixels)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    fresh, shipped = list(LogReader(got).raw_messages()), list(LogReader(want).raw_messages())
    assert len(fresh) == len(shipped), want.name
    for i, (g, w) in enumerate(zip(fresh, shipped, strict=True)):
        path = f"{want.name}#{i} {w.topic}"
        assert (g.topic, g.msgtype, g.log_time, g.publish_time) == (
            w.topic,
            w.msgtype,
            w.log_time,
            w.publish_time,
        ), path
        if g.data == w.data:
            continue
        gm, wm = store.deserialize_cdr(g.data, g.msgtype), store.deserialize_cdr(w.data, w.msgtype)
        if w.msgtype == "sensor_msgs/msg/CompressedImage":
            assert_close_value(gm.header, wm.header, f"{path}.header")
            assert gm.format == wm.format, path
            decode = partial(cv2.imdecode, flags=cv2.IMREAD_UNCHANGED)
            assert_close_pixels(decode(gm.data), decode(wm.data), path)
        else:
            assert len(g.data) == len(w.data), f"{path}: serialised length"
            assert_close_value(gm, wm, path)


@pytest.mark.slow
def test_committed_sample_logs_are_what_the_worlds_make(tmp_path: Path) -> None:
    # messages, not file bytes: the MCAP header names the occfuse version that wrote it
    write_samples(tmp_path, previews=False)
    for log in LOGS:
        assert_same_messages(tmp_path / f"{log}.mcap", SAMPLES / f"{log}.mcap")
        for suffix in (".pattern.pgm", ".pattern.yaml"):  # exact rasterising, plain files
            assert (tmp_path / f"{log}{suffix}").read_bytes() == (
                SAMPLES / f"{log}{suffix}"
            ).read_bytes(), log + suffix
        # the npz's arrays exactly; not its zip bytes, which Python's zipfile writes a little
        # differently from one patch release to another (3.11.2 and 3.11.7 differ)
        got_npz, want_npz = (np.load(d / f"{log}.pattern.npz") for d in (tmp_path, SAMPLES))
        assert sorted(got_npz.files) == sorted(want_npz.files), log
        for key in want_npz.files:
            assert np.array_equal(got_npz[key], want_npz[key]), f"{log}.pattern.npz: {key}"
    for truth in [f"{log}.truth.yaml" for log in LOGS] + ["calib_pattern.truth.yaml"]:
        got, want = (yaml.safe_load((d / truth).read_text()) for d in (tmp_path, SAMPLES))
        assert_close_value(got, want, truth)  # its plumb_bob is a least-squares fit
    got, want = (
        cv2.imread(str(d / "calib_pattern.png"), cv2.IMREAD_UNCHANGED) for d in (tmp_path, SAMPLES)
    )
    assert_close_pixels(got, want, "calib_pattern.png")
