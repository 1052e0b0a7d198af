"""The simulator: a world file in, a ROS 2 MCAP log and its ground-truth pattern grid out.

Every sensor stream is generated lazily in time order and merged, so memory does not grow with
the log. Each stream draws from its own random generator spawned from the seed, so the same
world and seed give identical messages. Topics and types are those of docs/ARCHITECTURE.md.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from occfuse.config import to_dict, yaml_dump
from occfuse.core.grid import Grid, GridSpec
from occfuse.io.atomic import atomic_path, check_outputs, write_bytes_atomic
from occfuse.io.grids import save_grid
from occfuse.io.log_writer import LogWriter, yaw_quaternion
from occfuse.sim.contacts import contacts
from occfuse.sim.rangers import laser_scan, sonar_axes, sonar_ring
from occfuse.sim.trajectory import DT, Trajectory, drive
from occfuse.sim.world import Faces, Fault, Mount, World, faces, world_bounds
from occfuse.types import Image, LaserScan, PoseStamped, RangeReading, Transform

log = logging.getLogger(__name__)

NS = 1_000_000_000
_Item = tuple[int, int, Callable[[LogWriter], None]]


@dataclass
class SimResult:
    """What :func:`simulate` wrote and how many messages of each kind."""

    log: Path
    outputs: list[Path]
    counts: dict[str, int] = field(default_factory=dict)
    duration_s: float = 0.0


def sidecar_paths(log: str | os.PathLike[str]) -> dict[str, Path]:
    """Files written beside ``LOG.mcap``: pattern grid (yaml, pgm, npz) and truth."""
    p = Path(log)
    stem = p.with_suffix("")
    return {
        "pattern_yaml": stem.with_name(stem.name + ".pattern.yaml"),
        "pattern_pgm": stem.with_name(stem.name + ".pattern.pgm"),
        "pattern_npz": stem.with_name(stem.name + ".pattern.npz"),
        "truth": stem.with_name(stem.name + ".truth.yaml"),
    }


def pattern_grid(world: World) -> Grid:
    """The ground truth: every wall and always-present obstacle rasterised, the rest free.

    Walls are filled as rectangles of their thickness (at least one cell) centred on their
    faces, extended into joints but not past open ends, obstacles as their polygons; a cell is
    occupied when its centre lies inside. Obstacles present only for a time window are left out.
    """
    xmin, ymin, xmax, ymax = world_bounds(world)
    res = world.resolution
    spec = GridSpec.from_bounds(xmin, ymin, xmax, ymax, res)
    img = np.zeros(spec.shape, np.uint8)
    for wall in world.walls:
        pts = list(wall.points) + ([wall.points[0]] if wall.closed else [])
        half = max(wall.thickness, res) / 2.0
        pairs = list(itertools.pairwise(np.array(pts, float)))
        for i, (a, b) in enumerate(pairs):
            d = b - a
            n = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12) * half
            e = d / max(float(np.hypot(*d)), 1e-12) * half
            # extend into joints so corners are solid; open ends (door jambs) stay exact
            ea = e if (wall.closed or i > 0) else 0 * e
            eb = e if (wall.closed or i < len(pairs) - 1) else 0 * e
            fill_polygon(img, spec, np.array([a - ea + n, b + eb + n, b + eb - n, a - ea - n]))
    for ob in world.obstacles:
        if ob.present is None:
            fill_polygon(img, spec, np.array(ob.polygon, float))
    meta = {"source": "occfuse simulate", "world": world.name, "kind": "pattern"}
    return Grid(img.astype(np.float32), spec, "map", meta)


def fill_polygon(img: np.ndarray, spec: GridSpec, poly: np.ndarray, value: int = 1) -> None:
    """Set the cells of ``img`` whose centres lie inside ``poly`` (world m, (k, 2)) to ``value``.

    Even-odd crossing test, vectorised over the polygon's bounding box of cells.
    """
    lo_r, lo_c = spec.world_to_cell(poly[:, 0].min(keepdims=True), poly[:, 1].min(keepdims=True))
    hi_r, hi_c = spec.world_to_cell(poly[:, 0].max(keepdims=True), poly[:, 1].max(keepdims=True))
    r0, c0 = max(int(lo_r[0]), 0), max(int(lo_c[0]), 0)
    r1, c1 = min(int(hi_r[0]), spec.shape[0] - 1), min(int(hi_c[0]), spec.shape[1] - 1)
    if r1 < r0 or c1 < c0:
        return
    rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
    x, y = spec.cell_to_world(rr, cc)
    inside = np.zeros(rr.shape, bool)
    a, b = poly, np.roll(poly, -1, axis=0)
    for (xa, ya), (xb, yb) in zip(a, b, strict=True):
        crosses = (ya > y) != (yb > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = xa + (y - ya) * (xb - xa) / (yb - ya)
        inside ^= crosses & (x < xi)
    img[r0 : r1 + 1, c0 : c1 + 1][inside] = value


def _mounted(pose: np.ndarray, mount: Mount) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array(
        [
            pose[0] + c * mount.x - s * mount.y,
            pose[1] + s * mount.x + c * mount.y,
            pose[2] + mount.yaw,
        ]
    )


def _times(duration: float, rate: float, phase: float = 0.0) -> np.ndarray:
    n = math.floor((duration - phase) * rate + 1e-9) + 1
    return phase + np.arange(max(n, 0)) / rate


def _in_fault(faults: tuple[Fault, ...], sensor: str, kind: str, t: float) -> bool:
    return any(f.sensor == sensor and f.kind == kind and f.start <= t < f.end for f in faults)


def _writer(fn: Callable[..., None], topic: str, value: Any) -> Callable[[LogWriter], None]:
    """A deferred ``fn(writer, topic, value)``: what a stream yields for the merge."""

    def put(writer: LogWriter) -> None:
        fn(writer, topic, value)

    return put


def _write_ranges(writer: LogWriter, topic: str, readings: list[RangeReading]) -> None:
    for reading in readings:
        writer.write_range(topic, reading)


class _Streams:
    """The generators of every topic, sharing the world, trajectory and per-stream RNGs."""

    def __init__(self, world: World, traj: Trajectory, seed: int) -> None:
        self.world = world
        self.traj = traj
        self.faces: Faces = faces(world)
        self.t0 = round(world.start_time * NS)
        names = ["laser", "sonar", "camera", "odom", "texture"]
        seqs = np.random.SeedSequence(seed).spawn(len(names))
        self.rng = {n: np.random.default_rng(s) for n, s in zip(names, seqs, strict=True)}
        self.counts: dict[str, int] = {}

    def _count(self, key: str, n: int = 1) -> None:
        self.counts[key] = self.counts.get(key, 0) + n

    def ns(self, t: float) -> int:
        return self.t0 + round(t * NS)

    def static_tf(self) -> Iterator[_Item]:
        s = self.world.sensors
        tfs: list[Transform] = []
        if s.laser is not None:
            m = s.laser.mount
            tfs.append(
                Transform(
                    self.t0,
                    "base_link",
                    s.laser.frame_id,
                    (m.x, m.y, m.z),
                    yaw_quaternion(m.yaw),
                    True,
                )
            )
        if s.sonar is not None:
            sp = s.sonar
            for k, a in enumerate(sonar_axes(sp)):
                xyz = (sp.ring_radius * math.cos(a), sp.ring_radius * math.sin(a), sp.height)
                tfs.append(
                    Transform(
                        self.t0, "base_link", f"sonar_{k}", xyz, yaw_quaternion(float(a)), True
                    )
                )
        if s.camera is not None:
            tfs.append(_camera_tf(self.t0, s.camera))
        if tfs:
            self._count("tf_static")
            yield (self.t0, 0, _writer(LogWriter.write_transforms, "/tf_static", tfs))

    def poses(self) -> Iterator[_Item]:
        spec = self.world.sensors.pose
        times = _times(self.traj.duration, spec.rate)
        for t, p in zip(times, self.traj.at(times), strict=True):
            msg = PoseStamped(
                self.ns(t), "map", (float(p[0]), float(p[1]), 0.0), yaw_quaternion(float(p[2]))
            )
            self._count("pose")
            yield (msg.stamp_ns, 1, _writer(LogWriter.write_pose, spec.topic, msg))

    def odometry(self) -> Iterator[_Item]:
        spec = self.world.sensors.pose
        odo = _odometry(self.traj, spec.odom_drift, self.rng["odom"])
        times = _times(self.traj.duration, spec.odom_rate)
        idx = np.clip(np.round(times / DT).astype(int), 0, odo.shape[0] - 1)
        for t, p in zip(times, odo[idx], strict=True):
            msg = PoseStamped(
                self.ns(t),
                "odom",
                (float(p[0]), float(p[1]), 0.0),
                yaw_quaternion(float(p[2])),
                "base_link",
            )
            self._count("odom")
            yield (msg.stamp_ns, 2, _writer(LogWriter.write_odometry, spec.odom_topic, msg))

    def laser(self) -> Iterator[_Item]:
        spec = self.world.sensors.laser
        if spec is None:
            return
        faults, rng = self.world.faults, self.rng["laser"]
        inc = math.radians(spec.step_deg)
        for t in _times(self.traj.duration, spec.rate, 0.5 / spec.rate):
            if _in_fault(faults, "laser", "dropout", t):
                continue
            pose = _mounted(self.traj.at(np.array([t]))[0], spec.mount)
            blind = _in_fault(faults, "laser", "max_range", t)
            r = laser_scan(spec, pose, self.faces, self.faces.present(t), rng, blind)
            scan = LaserScan(
                self.ns(t),
                spec.frame_id,
                -math.radians(spec.fov_deg / 2.0),
                inc,
                spec.min_range,
                spec.max_range,
                r,
            )
            self._count("laser")
            yield (scan.stamp_ns, 3, _writer(LogWriter.write_scan, spec.topic, scan))

    def sonar(self) -> Iterator[_Item]:
        spec = self.world.sensors.sonar
        if spec is None:
            return
        faults, rng = self.world.faults, self.rng["sonar"]
        fov = math.radians(spec.beam_width_deg)
        for t in _times(self.traj.duration, spec.rate, 0.25 / spec.rate):
            if _in_fault(faults, "sonar", "dropout", t):
                continue
            robot = self.traj.at(np.array([t]))[0]
            burst = 0.3 if _in_fault(faults, "sonar", "crosstalk", t) else None
            r = sonar_ring(spec, robot, self.faces, self.faces.present(t), rng, burst)
            stamp = self.ns(t)
            readings = [
                RangeReading(stamp, f"sonar_{k}", float(r[k]), spec.min_range, spec.max_range, fov)
                for k in range(spec.count)
            ]
            self._count("sonar", spec.count)
            yield (stamp, 4, _writer(_write_ranges, spec.topic, readings))

    def camera(self) -> Iterator[_Item]:
        spec = self.world.sensors.camera
        if spec is None:
            return
        from occfuse.sim.camera.model import CameraModel
        from occfuse.sim.camera.render import make_floor_texture

        model = CameraModel(spec)
        rng, faults = self.rng["camera"], self.world.faults
        texture = make_floor_texture(
            self.world.floor, world_bounds(self.world), self.rng["texture"], self.faces
        )
        see = self.faces.surface != 2  # the camera sees through glass
        for t in _times(self.traj.duration, spec.rate, 0.1 / spec.rate):
            if _in_fault(faults, "camera", "dropout", t):
                continue
            gain = 1.0 + rng.normal(0.0, self.world.floor.exposure_jitter)
            if _in_fault(faults, "camera", "overexposed", t):
                gain *= 3.5
            elif _in_fault(faults, "camera", "underexposed", t):
                gain *= 0.15
            robot = self.traj.at(np.array([t]))[0]
            bgr = model.render(
                robot, self.faces, self.faces.present(t) & see, texture, max(gain, 0.0), rng
            )
            ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, spec.jpeg_quality])
            assert ok
            stamp = self.ns(t)
            img = Image(stamp, spec.frame_id, "jpeg", buf.tobytes())
            info = model.camera_info(stamp)
            self._count("camera")

            def put(w: LogWriter, img: Image = img, info: Any = info) -> None:
                w.write_image(spec.topic, img)
                w.write_camera_info(spec.info_topic, info)

            yield (stamp, 5, put)


def _camera_tf(t0: int, spec: Any) -> Transform:
    """base_link -> camera optical frame (z forward along the view, x right, y down)."""
    m = spec.mount
    pitch = math.radians(spec.pitch_deg)
    # optical axes in base_link: rotate (yaw m.yaw) * (pitch down) * (optical from body)
    cy, sy, cp, sp = math.cos(m.yaw), math.sin(m.yaw), math.cos(pitch), math.sin(pitch)
    fwd = np.array([cp * cy, cp * sy, -sp])
    right = np.array([sy, -cy, 0.0])
    down = np.cross(fwd, right)
    rot = np.column_stack([right, down, fwd])
    return Transform(t0, "base_link", spec.frame_id, (m.x, m.y, m.z), _quat_from_matrix(rot), True)


def _quat_from_matrix(r: np.ndarray) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w) of a rotation matrix."""
    d = np.diag(r)

    def part(sign: tuple[float, float, float]) -> float:
        return math.sqrt(max(0.0, 1.0 + float(np.dot(sign, d)))) / 2.0

    w = part((1, 1, 1))
    x = math.copysign(part((1, -1, -1)), r[2, 1] - r[1, 2])
    y = math.copysign(part((-1, 1, -1)), r[0, 2] - r[2, 0])
    z = math.copysign(part((-1, -1, 1)), r[1, 0] - r[0, 1])
    return (x, y, z, w)


def _odometry(traj: Trajectory, drift: tuple[float, float], rng: np.random.Generator) -> np.ndarray:
    """Dead reckoning with a fixed scale error and a yaw random walk per metre, (n, 3)."""
    p = traj.pose
    dxy = np.diff(p[:, :2], axis=0)
    heading = p[:-1, 2]
    ds = dxy[:, 0] * np.cos(heading) + dxy[:, 1] * np.sin(heading)
    dyaw = np.diff(np.unwrap(p[:, 2]))
    scale = 1.0 + rng.normal(0.0, drift[0])
    yaw_noise = rng.normal(0.0, 1.0, ds.shape) * drift[1] * np.sqrt(np.abs(ds))
    yaw = p[0, 2] + np.concatenate([[0.0], np.cumsum(dyaw + yaw_noise)])
    step = ds * scale
    x = p[0, 0] + np.concatenate([[0.0], np.cumsum(step * np.cos(yaw[:-1] + dyaw / 2))])
    y = p[0, 1] + np.concatenate([[0.0], np.cumsum(step * np.sin(yaw[:-1] + dyaw / 2))])
    return np.stack([x, y, (yaw + math.pi) % (2 * math.pi) - math.pi], axis=1)


def simulate(
    world: World,
    out: str | os.PathLike[str],
    seed: int = 0,
    overwrite: bool = False,
    preview: str | os.PathLike[str] | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Simulate ``world`` and write the log, its pattern grid and truth file.

    Parameters
    ----------
    world
        The validated world.
    out
        The ``.mcap`` to write; ``.pattern.{yaml,pgm,npz}`` and ``.truth.yaml`` go beside it.
    seed
        Seeds every random stream; the same world and seed give identical messages.
    preview
        Also write a contact sheet PNG of a few camera frames.
    progress
        Called with the simulated time (s) as the log is written.
    """
    side = sidecar_paths(out)
    outputs = [Path(out), *side.values(), *([Path(preview)] if preview else [])]
    check_outputs(outputs, overwrite)
    traj = drive(world.robot)
    for c in contacts(world, traj):
        how = (
            f"into {c.what}"
            if c.distance_m == 0
            else f"{c.distance_m:.2f} m from {c.what}, closer than its radius "
            f"{world.robot.radius:g} m,"
        )
        log.warning(
            "world %s: the robot drives %s at t = %.1f s (%.2f, %.2f): no robot could record "
            "this log, and build-grid's footprint evidence would clear the obstacle; move the "
            "waypoints",
            world.name or "(unnamed)",
            how,
            c.t_s,
            c.x,
            c.y,
        )
    streams = _Streams(world, traj, seed)
    gens = [
        streams.static_tf(),
        streams.poses(),
        streams.odometry(),
        streams.laser(),
        streams.sonar(),
        streams.camera(),
    ]
    with LogWriter(out, overwrite=overwrite) as writer:
        for stamp, _, put in heapq.merge(*gens, key=lambda item: (item[0], item[1])):
            put(writer)
            if progress is not None:
                progress((stamp - streams.t0) / NS)
    grid = pattern_grid(world)
    save_grid(grid, side["pattern_yaml"], overwrite=overwrite)
    save_grid(grid, side["pattern_npz"], overwrite=overwrite)
    _write_truth(world, seed, traj, side["truth"], overwrite)
    if preview is not None:
        write_preview(out, preview, overwrite)
    return SimResult(Path(out), outputs, dict(streams.counts), traj.duration)


def _write_truth(world: World, seed: int, traj: Trajectory, path: Path, overwrite: bool) -> None:
    doc: dict[str, Any] = {
        "world": world.name,
        "seed": seed,
        "duration_s": round(traj.duration, 6),
        "robot": {"radius": world.robot.radius},
        "sensors": to_dict(world.sensors),
        "reference_boxes": [
            {
                "name": ob.name,
                "polygon": [list(p) for p in ob.polygon],
                "present": list(ob.present) if ob.present else None,
            }
            for ob in world.obstacles
            if ob.present is not None
        ],
    }
    if world.sensors.camera is not None:
        from occfuse.sim.camera.pattern import calibration_truth

        doc["camera"] = calibration_truth(world.sensors.camera)
    with atomic_path(path, overwrite) as tmp:
        tmp.write_text(yaml_dump(doc))


def write_preview(
    log: str | os.PathLike[str],
    out: str | os.PathLike[str],
    overwrite: bool = False,
    frames: int = 8,
) -> Path:
    """A contact sheet PNG of ``frames`` evenly spaced camera images of ``log``, 4 per row."""
    from occfuse.io.logs import LogReader

    reader = LogReader(log)
    topic = reader.select_topic("image")
    total = reader.topics()[topic].count
    pick = set(np.linspace(0, max(total - 1, 0), min(frames, max(total, 1))).round().astype(int))
    tiles: list[np.ndarray] = []
    for i, (_, img) in enumerate(reader.read(topic)):
        if i in pick:
            tile = img.bgr.copy()
            t = (img.stamp_ns % (1000 * NS)) / NS
            cv2.putText(
                tile,
                f"{t:.1f} s",
                (4, 14),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.45,
                (0, 255, 255),
                1,
                cv2.LINE_AA,
            )
            tiles.append(tile)
    if not tiles:
        tiles = [np.zeros((120, 160, 3), np.uint8)]
    while len(tiles) % 4:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[i : i + 4]) for i in range(0, len(tiles), 4)]
    sheet = np.vstack(rows)
    ok, png = cv2.imencode(".png", sheet)  # in memory: a write error is then Python's own
    if not ok:  # pragma: no cover - OpenCV does not fail on a valid uint8 image
        raise OSError(f"cannot encode the preview {out}")
    write_bytes_atomic(out, png.tobytes(), overwrite)
    return Path(out)
