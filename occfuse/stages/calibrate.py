"""``calibrate distortion|ground|profile``: the camera's parameters from a pattern image and logs.

Each function joins the log reader and the pure fits of :mod:`occfuse.core.calibration` and
writes its output (``camera.yaml``, ``profile.npz``) atomically.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from occfuse import __version__
from occfuse.config import to_dict
from occfuse.core import calibration as cal
from occfuse.core.frames import mount_2d
from occfuse.core.sensors.camera.profiles import GaussianProfile, HistogramProfile, fit_gaussian
from occfuse.errors import ConfigError, LogFormatError, OccfuseError
from occfuse.io.atomic import check_outputs
from occfuse.io.camera_files import CameraFile, ProfileFile, load_camera, save_camera, save_profile
from occfuse.io.hashing import file_sha256
from occfuse.io.logs import LogReader
from occfuse.io.tf import read_static_transforms
from occfuse.stages.camera import camera_file, camera_geometry
from occfuse.stages.poses import read_poses
from occfuse.types import Image, LaserScan

StrPath = str | os.PathLike[str]


class CalibrationError(OccfuseError):
    """A calibration could not be done from the data given (exit code 1)."""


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
    tr = read_static_transforms(reader).get("laser")
    return mount_2d(tr) if tr is not None else (0.0, 0.0, 0.0)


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
