"""Camera stages: ``calibrate distortion|ground|profile`` and the camera grid of ``build-grid``.

Each function joins the log reader, the pose track and the pure core
(:mod:`occfuse.core.camera`, :mod:`occfuse.core.calibration`) and writes its output atomically.
:class:`CameraIntegrator` is the piece ``build-grid`` uses to put camera frames into a
:class:`~occfuse.core.mapping.LogOddsMap` it is building, next to the range sensors.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from occfuse import __version__
from occfuse.build import BuildConfig, CameraOptions, file_sha256, grid_spec_for, read_poses
from occfuse.config import to_dict
from occfuse.core import calibration as cal
from occfuse.core.camera import CameraPipeline, FrameResult, make_pipeline
from occfuse.core.camera.geometry import CameraGeometry, PaperDistortion, mount_from_optical
from occfuse.core.camera.profiles import (
    GaussianProfile,
    HistogramProfile,
    fit_gaussian,
)
from occfuse.core.grid import Grid
from occfuse.core.mapping import LogOddsMap
from occfuse.core.poses import PoseTrack
from occfuse.errors import ConfigError, LogFormatError, OccfuseError, UsageError
from occfuse.io.atomic import atomic_path, check_outputs
from occfuse.io.camera_files import (
    CameraFile,
    Mount,
    ProfileFile,
    load_camera,
    load_profile,
    save_camera,
    save_profile,
)
from occfuse.io.logs import LogReader
from occfuse.types import CameraInfo, Image, LaserScan

log = logging.getLogger(__name__)

StrPath = str | os.PathLike[str]
ProfileArg = str | os.PathLike[str] | GaussianProfile | HistogramProfile


class CalibrationError(OccfuseError):
    """A calibration could not be done from the data given (exit code 1)."""


DEFAULT_OPTIONS = CameraOptions()


# ---- camera and profile inputs --------------------------------------------------------------


def _first_camera_info(reader: LogReader) -> CameraInfo:
    topic = reader.select_topic("camera_info")
    for _, msg in reader.read(topic):
        if isinstance(msg, CameraInfo):
            return msg
    raise LogFormatError(f"no CameraInfo message on {topic}", reader.path)


def _tf_mount(reader: LogReader, frame: str = "camera") -> Mount | None:
    tf_topics = [t for t, info in reader.topics().items() if info.kind == "tf"]
    for _, transforms in reader.read(tf_topics):
        for tr in transforms:
            if tr.static and tr.child == frame:
                pitch, yaw = mount_from_optical(tr.rotation)
                x, y, z = tr.translation
                return Mount(x, y, z, yaw, pitch)
    return None


def camera_file(camera: StrPath | CameraFile, reader: LogReader | None = None) -> CameraFile:
    """A camera file, completed from the log: ``CameraInfo`` intrinsics, ``/tf_static`` mount."""
    cf = camera if isinstance(camera, CameraFile) else load_camera(camera)
    if cf.from_camera_info:
        if reader is None:
            raise UsageError("the camera's intrinsics come from a log's CameraInfo; give a log")
        cf = cf.with_camera_info(_first_camera_info(reader))
    if cf.floor is None and cf.mount is None and reader is not None:
        mount = _tf_mount(reader)
        if mount is not None:
            log.info("camera mount from /tf_static: %s", mount)
            cf = CameraFile(cf.width, cf.height, cf.distortion, False, None, mount, cf.calibration)
    return cf


def camera_geometry(
    camera: StrPath | CameraFile, reader: LogReader | None = None
) -> CameraGeometry:
    """The :class:`CameraGeometry` of a camera file (completed from the log where needed)."""
    cf = camera_file(camera, reader)
    return cf.geometry(camera if not isinstance(camera, CameraFile) else None)


def floor_patch_gaussian(images: Iterable[np.ndarray], quantile: float = 0.99) -> GaussianProfile:
    """Eq. 11-12's floor colour from the bottom-centre of images (assumed free floor)."""
    pixels = []
    for bgr in images:
        h, w = bgr.shape[:2]
        patch = bgr[int(0.85 * h) :, int(0.3 * w) : int(0.7 * w)]
        pixels.append(cv2.cvtColor(patch, cv2.COLOR_BGR2HSV_FULL).reshape(-1, 3))
    if not pixels:
        raise LogFormatError("no images to take the floor colour from")
    return fit_gaussian(np.concatenate(pixels), quantile)


def resolve_profile(
    profile: ProfileArg, reader: LogReader, topic: str
) -> GaussianProfile | HistogramProfile:
    """``gaussian`` (floor colour from the first images), ``gaussian:PROFILE.npz``, a
    ``profile.npz`` (its histograms), or a profile object."""
    if isinstance(profile, GaussianProfile | HistogramProfile):
        return profile
    text = str(profile)
    if text == "gaussian":
        images = []
        for _, msg in reader.read(topic):
            if isinstance(msg, Image):
                images.append(msg.bgr)
            if len(images) >= 10:
                break
        return floor_patch_gaussian(images)
    if text.startswith("gaussian:"):
        pf = load_profile(text.split(":", 1)[1])
        if pf.gaussian is None:
            raise ConfigError("profile has no Gaussian floor colour", text.split(":", 1)[1])
        return pf.gaussian
    return load_profile(text).histogram


# ---- build-grid ----------------------------------------------------------------------------


@dataclass
class CameraHealth:
    """What happened to the camera's images."""

    messages: int = 0
    used: int = 0
    pose_gap: int = 0
    skipped: int = 0
    overexposed: int = 0  # frames rejected: the floor view too bright to tell colours apart
    underexposed: int = 0  # frames rejected: too dark
    beams_hit: int = 0
    beams_free: int = 0

    def as_dict(self) -> dict[str, Any]:
        """Plain data for meta and reports: counts, and each frame count's share."""
        d: dict[str, Any] = dict(self.__dict__)
        if self.messages:
            keys = ("used", "pose_gap", "skipped", "overexposed", "underexposed")
            d["share"] = {k: round(d[k] / self.messages, 4) for k in keys}
        return d


def exposure_fault(floor_view: np.ndarray, brightness: tuple[float, float]) -> str | None:
    """``overexposed`` / ``underexposed`` when the mean brightness (0-255) of the part of a
    frame that shows the floor lies outside ``brightness``, else None.

    A burnt-out or black frame holds no colour to tell floor from obstacle, and its pixels
    would read as whatever the profile says of white or black: such frames are not integrated.
    """
    mean = float(floor_view.mean()) if floor_view.size else 128.0
    if mean > brightness[1]:
        return "overexposed"
    if mean < brightness[0]:
        return "underexposed"
    return None


class CameraIntegrator:
    """Puts camera images into a :class:`LogOddsMap` as they stream by (for ``build-grid``).

    Usage in a message loop: ``cam = CameraIntegrator(pipeline, out, track, max_gap_ns)``; for
    each :class:`~occfuse.types.Image` on the camera topic ``cam.image(msg)``; ``cam.health``.
    """

    def __init__(
        self,
        pipeline: CameraPipeline,
        out: LogOddsMap,
        track: PoseTrack,
        max_gap_ns: int = 200_000_000,
        every: int = 1,
        topic: str | None = None,
        brightness: tuple[float, float] = (0.0, 255.0),
    ) -> None:
        self.pipeline, self.out, self.track, self.topic = pipeline, out, track, topic
        self.brightness = brightness
        self.max_gap, self.every = max_gap_ns, max(1, every)
        self.health = CameraHealth()
        self.debug: tuple[np.ndarray, FrameResult] | None = None
        self.debug_index: int | None = None

    def image(self, msg: Image) -> None:
        """Integrate one image at its stamp's interpolated pose."""
        h = self.health
        h.messages += 1
        if (h.messages - 1) % self.every:
            h.skipped += 1
            return
        pose, ok = self.track.lookup(np.array([msg.stamp_ns]), self.max_gap)
        if not ok[0]:
            h.pose_gap += 1
            return
        bgr = msg.bgr
        lk = self.pipeline.lookup
        if bgr.shape[1] != lk.width or bgr.shape[0] < lk.row0 + lk.matrix.shape[1] // lk.width:
            raise LogFormatError(
                f"image of {bgr.shape[1]}x{bgr.shape[0]} px does not match the camera calibration",
                hint="calibrate this camera",
            )
        fault = exposure_fault(bgr[lk.row0 :], self.brightness)
        if fault is not None:
            setattr(h, fault, getattr(h, fault) + 1)
            return
        res = self.pipeline.integrate(self.out, bgr, (pose[0, 0], pose[0, 1], pose[0, 2]))
        h.used += 1
        h.beams_hit += int(res.beams.hit.sum())
        h.beams_free += int((~res.beams.hit & np.isfinite(res.beams.range)).sum())
        if self.debug_index is not None and h.used - 1 == self.debug_index:
            self.debug = (bgr, res)


def camera_pipeline(
    geom: CameraGeometry,
    profile: GaussianProfile | HistogramProfile,
    resolution: float,
    options: CameraOptions = DEFAULT_OPTIONS,
) -> CameraPipeline:
    """The per-image pipeline for a camera, profile and grid resolution."""
    return make_pipeline(
        geom, profile, resolution, options.max_range, options.visibility, options.model
    )


def integrate_camera(
    reader: LogReader,
    track: PoseTrack,
    out: LogOddsMap,
    camera: StrPath | CameraFile,
    profile: ProfileArg = "gaussian",
    options: CameraOptions = DEFAULT_OPTIONS,
    max_gap_ns: int = 200_000_000,
) -> CameraIntegrator:
    """Set up a :class:`CameraIntegrator` for ``out`` from a log, camera file and profile.

    Feed it the images of ``options.topic`` (or the log's image topic); ``integrator.topic``
    says which.
    """
    topic = reader.select_topic("image", options.topic)
    geom = camera_geometry(camera, reader)
    prof = resolve_profile(profile, reader, topic)
    pipe = camera_pipeline(geom, prof, out.spec.resolution_m, options)
    return CameraIntegrator(pipe, out, track, max_gap_ns, options.every, topic, options.brightness)


@dataclass
class CameraGridResult:
    """The camera grid, the camera's health and the debug images written."""

    grid: Grid
    health: CameraHealth
    debug_files: list[Path] = field(default_factory=list)


def camera_grid(
    log_path: StrPath,
    camera: StrPath | CameraFile,
    profile: ProfileArg = "gaussian",
    config: BuildConfig | None = None,
    options: CameraOptions = DEFAULT_OPTIONS,
    debug_dir: StrPath | None = None,
    debug_frame: int = 0,
    progress: Callable[[float], None] | None = None,
) -> CameraGridResult:
    """``build-grid --sensor camera``: the occupancy grid of a log's camera alone.

    Parameters
    ----------
    log_path
        An ``.mcap`` file or rosbag2 folder with images and poses.
    camera
        ``camera.yaml`` (any of the forms of :mod:`occfuse.io.camera_files`).
    profile
        ``gaussian``, ``gaussian:profile.npz``, ``profile.npz`` or a profile object.
    config
        Grid extent, pose topic and gap, mapping clamp (as for the range sensors).
    debug_dir
        Write the images of the paper's Figs. 3-7 for the ``debug_frame``-th used image.
    """
    config = config or BuildConfig()
    reader = LogReader(log_path)
    track = read_poses(reader, reader.select_topic("pose", config.poses.topic))
    spec = grid_spec_for(track, config.grid)
    out = LogOddsMap(spec, config.mapping.clamp_min, config.mapping.clamp_max)
    integ = integrate_camera(
        reader, track, out, camera, profile, options, int(config.poses.max_gap * 1e9)
    )
    if debug_dir is not None:
        integ.debug_index = debug_frame
    topic = str(integ.topic)
    t0, t1 = int(track.stamps_ns[0]), int(track.stamps_ns[-1])
    for i, (_, msg) in enumerate(reader.read(topic)):
        if isinstance(msg, Image):
            integ.image(msg)
            if progress is not None and i % 20 == 0 and t1 > t0:
                progress(min(max((msg.stamp_ns - t0) / (t1 - t0), 0.0), 1.0))
    if integ.health.used == 0:
        raise LogFormatError(
            f"no camera image on {topic} could be placed",
            log_path,
            "check the pose topic and the image stamps",
        )
    files: list[Path] = []
    if debug_dir is not None and integ.debug is not None:
        files = write_debug_images(debug_dir, integ.pipeline, *integ.debug)
    meta = {
        "occfuse_version": __version__,
        "stage": "build-grid",
        "sensors": ["camera"],
        "method": "camera",
        "topics": {"image": topic},
        "profile": profile
        if isinstance(profile, str | os.PathLike) and not isinstance(profile, GaussianProfile)
        else type(profile).__name__,
        "camera_model": to_dict(options.model),
        "visibility": to_dict(options.visibility),
        "config": to_dict(config),
        "inputs": [{"path": str(log_path), "sha256": file_sha256(log_path)}],
        "health": {"camera": integ.health.as_dict()},
    }
    meta["profile"] = str(meta["profile"])
    return CameraGridResult(out.to_grid(meta), integ.health, files)


# ---- debug images (the paper's Figs. 3-7) ------------------------------------------------------


def debug_images(pipe: CameraPipeline, bgr: np.ndarray, res: FrameResult) -> dict[str, np.ndarray]:
    """Images for one frame: ``undistorted`` (Fig. 3), ``birdseye`` (Fig. 5), ``cells`` (Fig. 6
    left: per-cell pOcc, white free) and ``postprocessed`` (Fig. 6/7 right: the beams' free space
    up to each border, borders black). Bird's-eye images have the robot at the bottom, forward up.
    """
    lk = pipe.lookup
    crop = bgr[lk.row0 :].astype(np.float32)
    birds = lk.to_cells(crop)
    view = lk.in_view[..., None]
    birds = np.where(view, birds, 128).clip(0, 255).astype(np.uint8)
    cells = np.where(lk.in_view, 255 * (1 - np.nan_to_num(res.cells, nan=0.5)), 128)
    post = np.full(lk.shape, 128, np.float32)
    step = lk.beam_dist
    flat = post.ravel()
    for b in range(len(lk.beam_angles)):
        ok = lk.beam_cells[b] >= 0
        if not ok.any() or not np.isfinite(res.beams.range[b]):
            continue
        before = ok & (step < res.beams.range[b])
        flat[lk.beam_cells[b][before]] = 255
        if res.beams.hit[b]:
            k = int(np.searchsorted(step, res.beams.range[b]))
            if k < len(step) and lk.beam_cells[b][k] >= 0:
                flat[lk.beam_cells[b][k]] = 0

    def up(a: np.ndarray) -> np.ndarray:  # local rows go along +y (left); forward = +x
        return np.ascontiguousarray(np.rot90(a, 1))

    geom = pipe.geometry
    return {
        "undistorted": undistort_image(geom, bgr) if geom is not None else bgr,
        "birdseye": up(birds),
        "cells": up(cells.astype(np.uint8)),
        "postprocessed": up(post.astype(np.uint8)),
        "original": bgr,
    }


def undistort_image(geom: CameraGeometry, bgr: np.ndarray) -> np.ndarray:
    """Fig. 3: the image with eq. 1-3 removed (ideal pixels on the observed pixel grid)."""
    h, w = bgr.shape[:2]
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    obs = geom.distortion.distort(np.column_stack([uu.ravel(), vv.ravel()]), 2.0 * (w + h))
    maps = obs.reshape(h, w, 2).astype(np.float32)
    return cv2.remap(
        bgr, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
    )


def write_debug_images(
    folder: StrPath, pipe: CameraPipeline, bgr: np.ndarray, res: FrameResult
) -> list[Path]:
    """Write :func:`debug_images` as PNGs into ``folder`` (created if missing)."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    written = []
    for name, img in debug_images(pipe, bgr, res).items():
        path = d / f"{name}.png"
        ok, buf = cv2.imencode(".png", img)
        if ok:
            with atomic_path(path) as tmp:
                tmp.write_bytes(buf.tobytes())
            written.append(path)
    return written


# ---- calibrate ----------------------------------------------------------------------------


def calibrate_distortion(
    png: StrPath, out: StrPath, overwrite: bool = False, camera: StrPath | None = None
) -> cal.DistortionFit:
    """``calibrate distortion``: fit eq. 1-3 to the straight-line pattern image, write camera.yaml.

    An existing ``camera`` file's other parts (floor, mount) are kept.
    """
    check_outputs([out], overwrite or (camera is not None and Path(camera) == Path(out)))
    img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ConfigError("cannot read the pattern image", png, "give a PNG or JPEG file")
    lines = cal.detect_pattern_lines(img)
    if len(lines) < 4:
        raise CalibrationError(
            f"found only {len(lines)} straight lines in the pattern",
            png,
            "use an image of the paper's line pattern (Fig. 2)",
        )
    fit = cal.fit_distortion(lines, img.shape[1], img.shape[0])
    base = load_camera(camera) if camera is not None else CameraFile()
    calib = dict(base.calibration)
    calib["distortion"] = fit.report()
    cf = CameraFile(
        img.shape[1], img.shape[0], fit.distortion, False, base.floor, base.mount, calib
    )
    save_camera(out, cf, overwrite=True)
    return fit


def _laser_mount(reader: LogReader) -> tuple[float, float, float]:
    tf_topics = [t for t, info in reader.topics().items() if info.kind == "tf"]
    for _, transforms in reader.read(tf_topics):
        for tr in transforms:
            if tr.static and tr.child == "laser":
                p = tr.to_2d()
                return p.x, p.y, p.yaw
    return 0.0, 0.0, 0.0


def calibrate_ground(
    log_path: StrPath,
    camera: StrPath,
    out: StrPath,
    overwrite: bool = False,
) -> cal.GroundFit:
    """``calibrate ground``: fit eq. 4-7 from the reference-box passes of a still robot.

    For every image the red box's floor contact (the lowest box pixel per column, corrected by
    eq. 1-3) is matched to the laser's points on the box (in ``base_link``); frames are grouped
    by box position.
    """
    check_outputs([out], overwrite or Path(camera) == Path(out))
    reader = LogReader(log_path)
    cf = camera_file(camera, reader)
    if cf.distortion is None or cf.width is None:
        raise ConfigError(
            "camera.yaml has no distortion", camera, "run occfuse calibrate distortion first"
        )
    lmount = _laser_mount(reader)
    scans: list[LaserScan] = [
        m for _, m in reader.read(reader.select_topic("laser")) if isinstance(m, LaserScan)
    ]
    stamps = np.array([s.stamp_ns for s in scans])
    if not scans:
        raise LogFormatError("no laser scans to locate the reference box", log_path)
    ranges = np.array([np.where(np.isfinite(s.ranges), s.ranges, s.range_max) for s in scans])
    background = np.median(ranges, axis=0)
    obs: list[cal.BoxObservation] = []
    for _, msg in reader.read(reader.select_topic("image")):
        if not isinstance(msg, Image) or not len(scans):
            continue
        scan = scans[int(np.argmin(np.abs(stamps - msg.stamp_ns)))]
        o = cal.box_observation(
            msg.bgr, cf.distortion, scan.angles, scan.ranges, background, lmount
        )
        if o is not None:
            obs.append(o)
    if len(obs) < 3:
        raise CalibrationError(
            f"the reference box was found in only {len(obs)} images",
            log_path,
            "record the red reference box at several positions",
        )
    fit = cal.fit_ground(cal.group_observations(obs))
    calib = dict(cf.calibration)
    calib["ground"] = fit.report()
    save_camera(
        out,
        CameraFile(cf.width, cf.height, cf.distortion, False, fit.floor, cf.mount, calib),
        overwrite=True,
    )
    return fit


@dataclass
class ProfileReport:
    """What ``calibrate profile`` learned: label counts, empty bins, the Gaussian colour."""

    images: int
    free: int
    occupied: int
    empty_bins: int
    gaussian: GaussianProfile

    def as_dict(self) -> dict[str, Any]:
        """Plain data."""
        return {
            "images": self.images,
            "free_pixels": self.free,
            "occupied_pixels": self.occupied,
            "empty_bins": self.empty_bins,
            "gaussian": to_dict(self.gaussian),
        }


def calibrate_profile(
    log_path: StrPath,
    camera: StrPath | CameraFile,
    labels: str = "laser",
    out: StrPath = "profile.npz",
    overwrite: bool = False,
    images: int = 30,
    max_range: float = 5.0,
) -> ProfileReport:
    """``calibrate profile``: eq. 13's histograms and eq. 11-12's floor colour from a log.

    Pixels are labelled free/occupied by the first obstacle along their azimuth from the
    laser's scan at the image time (``labels="laser"``) or by ray casting in a pattern grid
    (``labels=PATTERN.yaml|.npz``) from the robot's pose. ``images`` evenly spaced frames are used.
    """
    check_outputs([out], overwrite)
    reader = LogReader(log_path)
    geom = camera_geometry(camera, reader)
    img_topic = reader.select_topic("image")
    all_imgs = [m for _, m in reader.read(img_topic) if isinstance(m, Image)]
    if not all_imgs:
        raise LogFormatError(f"no images on {img_topic}", log_path)
    pick = np.unique(np.linspace(0, len(all_imgs) - 1, min(images, len(all_imgs))).round())
    chosen = [all_imgs[int(i)] for i in pick]
    table = cal.PixelTable.build(geom, max_range)
    if labels == "laser":
        lmount = _laser_mount(reader)
        scans = [
            m for _, m in reader.read(reader.select_topic("laser")) if isinstance(m, LaserScan)
        ]
        stamps = np.array([s.stamp_ns for s in scans])

        def label(img: Image) -> np.ndarray:
            scan = scans[int(np.argmin(np.abs(stamps - img.stamp_ns)))]
            return table.labels_from_scan(scan.angles, scan.ranges, scan.range_max, lmount)
    else:
        from occfuse.io.grids import load_grid

        pattern = load_grid(labels)
        track = read_poses(reader, reader.select_topic("pose"))

        def label(img: Image) -> np.ndarray:
            pose = track.at(img.stamp_ns)
            return table.labels_from_pattern(pattern.occupancy, pattern.spec, tuple(pose))

    hist = HistogramProfile()
    free_px = []
    n_free = n_occ = 0
    for img in chosen:
        lab = label(img)
        hsv = cv2.cvtColor(img.bgr, cv2.COLOR_BGR2HSV_FULL)[table.row0 :].reshape(-1, 3)
        hist = cal.add_to_histogram(hist, hsv, lab)
        n_free += int((lab == 0).sum())
        n_occ += int((lab == 1).sum())
        free_px.append(hsv[lab == 0][::7])
    gauss = fit_gaussian(np.concatenate(free_px))
    report = ProfileReport(len(chosen), n_free, n_occ, hist.empty_bins(), gauss)
    meta = {
        "occfuse_version": __version__,
        "stage": "calibrate-profile",
        "labels": str(labels),
        "inputs": [{"path": str(log_path), "sha256": file_sha256(log_path)}],
        "report": report.as_dict(),
    }
    save_profile(out, ProfileFile(hist, gauss, meta), overwrite=True)
    return report


def truth_geometry(truth_yaml: StrPath) -> CameraGeometry:
    """The true camera of a sample log's ``*.truth.yaml`` (for tests and benchmarks)."""
    return camera_geometry(truth_yaml)


__all__ = [
    "CalibrationError",
    "CameraGridResult",
    "CameraHealth",
    "CameraIntegrator",
    "CameraOptions",
    "PaperDistortion",
    "calibrate_distortion",
    "calibrate_ground",
    "calibrate_profile",
    "camera_geometry",
    "camera_grid",
    "camera_pipeline",
    "integrate_camera",
    "resolve_profile",
    "write_debug_images",
]
