"""The camera's part of ``build-grid``: camera files completed from the log, colour profiles,
and :class:`CameraIntegrator`, which puts camera frames into a
:class:`~occfuse.core.mapping.LogOddsMap` being built next to the range sensors; the paper's
Figs. 3-7 of one frame for ``--debug-dir``.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from occfuse.core.frames import static_chain_3d
from occfuse.core.mapping import LogOddsMap
from occfuse.core.sensors.camera.geometry import CameraGeometry, mount_from_optical
from occfuse.core.sensors.camera.pipeline import (
    CameraPipeline,
    FrameResult,
    exposure_fault,
    make_pipeline,
)
from occfuse.core.sensors.camera.profiles import (
    GaussianProfile,
    HistogramProfile,
    fit_gaussian,
)
from occfuse.errors import ConfigError, DecodeError, LogFormatError, OccfuseError, UsageError
from occfuse.io.atomic import atomic_path
from occfuse.io.camera_files import (
    CameraFile,
    Mount,
    load_camera,
    load_profile,
)
from occfuse.io.logs import LogReader
from occfuse.io.tf import read_static_transforms
from occfuse.stages.build_config import CameraOptions
from occfuse.stages.poses import Track
from occfuse.types import CameraInfo, Image

log = logging.getLogger(__name__)

StrPath = str | os.PathLike[str]
ProfileArg = str | os.PathLike[str] | GaussianProfile | HistogramProfile


DEFAULT_OPTIONS = CameraOptions()


# ---- camera and profile inputs --------------------------------------------------------------


def _first_camera_info(reader: LogReader) -> CameraInfo:
    topic = reader.select_topic("camera_info")
    for _, msg in reader.read(topic):
        if isinstance(msg, CameraInfo):
            return msg
    raise LogFormatError(f"no CameraInfo message on {topic}", reader.path)


def _image_frame(reader: LogReader) -> str:
    """The frame of the log's camera images (``camera`` when none says)."""
    try:
        topic = reader.select_topic("image")
    except OccfuseError:
        return "camera"
    for _, msg in reader.read(topic):
        if isinstance(msg, Image) and msg.frame_id:
            return msg.frame_id
        break
    return "camera"


def _tf_mount(reader: LogReader, frame: str | None = None, base: str = "base_link") -> Mount | None:
    """The camera's mount from the static TF tree: the optical frame's pose in ``base`` along
    a chain of any depth (``base_link -> camera_link -> camera_optical_frame``)."""
    static = read_static_transforms(reader)
    frame = frame or _image_frame(reader)
    pose = static_chain_3d(static, base, frame)
    if pose is None and base == "base_link":
        pose = static_chain_3d(static, "base_footprint", frame)
    if pose is None:
        tr = static.get(frame)  # mounted elsewhere: its own transform, as older logs need
        if tr is None:
            return None
        pose = (tr.translation, tr.rotation)
    (x, y, z), q = pose
    pitch, yaw = mount_from_optical(q)
    return Mount(x, y, z, yaw, pitch)


def camera_file(camera: StrPath | CameraFile, reader: LogReader | None = None) -> CameraFile:
    """A camera file, completed from the log: ``CameraInfo`` intrinsics, ``/tf_static`` mount."""
    cf = camera if isinstance(camera, CameraFile) else load_camera(camera)
    if cf.from_camera_info:
        if reader is None:
            raise UsageError("the camera's intrinsics come from a log's CameraInfo; give a log")
        info = _first_camera_info(reader)
        k = np.asarray(info.k, float).reshape(-1)
        if k.size < 5 or not (np.isfinite(k).all() and k[0] > 0 and k[4] > 0):
            raise LogFormatError(
                f"the log's CameraInfo has no focal length (K = {k.tolist()[:9]}: an "
                "uncalibrated camera driver)",
                reader.path,
                "calibrate the camera (occfuse calibrate distortion) and give its camera.yaml",
            )
        known = ("plumb_bob", "rational_polynomial", "equidistant", "fisheye", "")
        if info.distortion_model.lower() not in known:
            raise LogFormatError(
                f"the log's CameraInfo has distortion model {info.distortion_model[:40]!r}, "
                "not one occfuse reads (plumb_bob, rational_polynomial, equidistant)",
                reader.path,
                "calibrate the camera (occfuse calibrate distortion) and give its camera.yaml",
            )
        cf = cf.with_camera_info(info)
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
    skipped: int = 0  # by camera.every, or repeating the stamp of the frame before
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


def _is_grey(bgr: np.ndarray) -> bool:
    """Whether an image holds no colour: its channels agree (within 2 levels) on a sample."""
    sample = bgr[::7, ::7].astype(np.int16)
    return bool(
        np.abs(sample[..., 0] - sample[..., 1]).max(initial=0) <= 2
        and np.abs(sample[..., 1] - sample[..., 2]).max(initial=0) <= 2
    )


class CameraIntegrator:
    """Puts camera images into a :class:`LogOddsMap` as they stream by (for ``build-grid``).

    Usage in a message loop: ``cam = CameraIntegrator(pipeline, out, track, max_gap_ns)``; for
    each :class:`~occfuse.types.Image` on the camera topic ``cam.image(msg)``; ``cam.health``.
    """

    def __init__(
        self,
        pipeline: CameraPipeline,
        out: LogOddsMap,
        track: Track,
        max_gap_ns: int = 200_000_000,
        every: int = 1,
        topic: str | None = None,
        brightness: tuple[float, float] = (0.0, 255.0),
        path: str | os.PathLike[str] | None = None,
    ) -> None:
        self.pipeline, self.out, self.track, self.topic = pipeline, out, track, topic
        self.brightness, self.path = brightness, path
        self._last_stamp: int | None = None
        self._warned_grey = False
        self.max_gap, self.every = max_gap_ns, max(1, every)
        self.health = CameraHealth()
        self.debug: tuple[np.ndarray, FrameResult] | None = None
        self.debug_index: int | None = None

    def image(self, msg: Image) -> None:
        """Integrate one image at its stamp's interpolated pose."""
        h = self.health
        h.messages += 1
        if (h.messages - 1) % self.every or msg.stamp_ns == self._last_stamp:
            h.skipped += 1  # (a frame repeating the stamp before it is the same frame again)
            return
        self._last_stamp = msg.stamp_ns
        pose, ok = self.track.lookup(np.array([msg.stamp_ns]), self.max_gap)
        if not ok[0]:
            h.pose_gap += 1
            return
        try:
            bgr = msg.bgr
        except DecodeError as err:
            if "unsupported raw image encoding" not in str(err):
                raise
            raise LogFormatError(
                f"{err} on {self.topic}",
                self.path,
                "record bgr8, rgb8, mono8 or compressed (jpeg/png) images, or convert the log's "
                "images (e.g. with image_transport republish)",
            ) from err
        lk = self.pipeline.lookup
        height = lk.row0 + lk.matrix.shape[1] // lk.width
        if bgr.shape[1] != lk.width or bgr.shape[0] != height:
            raise LogFormatError(
                f"an image on {self.topic} is {bgr.shape[1]}x{bgr.shape[0]} px, the camera "
                f"calibration is for {lk.width}x{height} px",
                self.path,
                "calibrate the camera at the size the log records (occfuse calibrate), or give "
                "the camera file of that size",
            )
        if not self._warned_grey and _is_grey(bgr):
            self._warned_grey = True
            log.warning(
                "%s: the images on %s have no colour (mono or grey): the colour profile cannot "
                "tell the floor from obstacles in them, and the camera's grid will be wrong; "
                "record colour images (or calibrate the profile on these)",
                self.path, self.topic,
            )  # fmt: skip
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
    track: Track,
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
    return CameraIntegrator(
        pipe, out, track, max_gap_ns, options.every, topic, options.brightness, reader.path
    )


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


def write_debug_images(folder: StrPath, images: dict[str, np.ndarray]) -> list[Path]:
    """Write :func:`debug_images` as PNGs into ``folder`` (created if missing)."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    written = []
    for name, img in images.items():
        path = d / f"{name}.png"
        ok, buf = cv2.imencode(".png", img)
        if ok:
            with atomic_path(path) as tmp:
                tmp.write_bytes(buf.tobytes())
            written.append(path)
    return written


def truth_geometry(truth_yaml: StrPath) -> CameraGeometry:
    """The true camera of a sample log's ``*.truth.yaml`` (for tests and benchmarks)."""
    return camera_geometry(truth_yaml)
