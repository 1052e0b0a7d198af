"""The three camera calibrations on the simulator's calibration data, against *.truth.yaml."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from occfuse.core import calibration as cal
from occfuse.core.sensors.camera.geometry import PaperDistortion, monotone_radius
from occfuse.io.camera_files import load_camera, load_profile
from occfuse.stages import calibrate as cs
from occfuse.stages.camera import camera_geometry

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


@pytest.fixture(scope="module")
def calibrated(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, cal.DistortionFit, cal.GroundFit]:
    d = tmp_path_factory.mktemp("cal")
    cam = d / "camera.yaml"
    dfit = cs.calibrate_distortion(SAMPLES / "calib_pattern.png", cam)
    gfit = cs.calibrate_ground(SAMPLES / "calib_ground.mcap", cam, cam)
    return cam, dfit, gfit


@pytest.fixture(scope="module")
def lines() -> list[np.ndarray]:
    img = cv2.imread(str(SAMPLES / "calib_pattern.png"), cv2.IMREAD_GRAYSCALE)
    return cal.detect_pattern_lines(img)


def test_distortion_makes_lines_straight(calibrated: tuple, lines: list[np.ndarray]) -> None:
    _, fit, _ = calibrated
    assert fit.rms_after < 0.5 and fit.rms_after < fit.rms_before
    assert fit.monotone and fit.lines >= 20
    truth = camera_geometry(SAMPLES / "calib_pattern.truth.yaml").distortion
    uu, vv = np.meshgrid(np.arange(0, 320, 8.0), np.arange(0, 240, 8.0))
    uv = np.column_stack([uu.ravel(), vv.ravel()])
    got = fit.distortion.corrected(uv) + fit.distortion.centre
    want = truth.corrected(uv) + truth.centre
    assert np.abs(got - want).max() < 0.5  # the same ideal pixels everywhere in the image
    assert cal.straightness_rms(lines, fit.distortion) < 0.5


def test_the_residual_is_scale_free(lines: list[np.ndarray]) -> None:
    r2 = 200.0**2
    q = np.array([159.5, 119.5, -0.3, 0.0, 0.0])  # a correction that shrinks the corners
    shrunk = cal._corrected(lines, q, r2)
    rms = lambda pts: math.sqrt(np.mean(np.sum(np.concatenate(pts) ** 2, 1)))  # noqa: E731
    assert rms(shrunk) == pytest.approx(rms([p - q[:2] for p in lines]))


def test_a_folding_correction_is_caught() -> None:
    fold = PaperDistortion(159.5, 119.5, -2e-5)
    assert monotone_radius(fold, 200.0) < 200.0
    assert monotone_radius(PaperDistortion(159.5, 119.5, 8e-7), 200.0) == 200.0


def test_ground_reproduces_the_floor(calibrated: tuple) -> None:
    cam, _, fit = calibrated
    truth = camera_geometry(SAMPLES / "calib_ground.truth.yaml")
    got = load_camera(cam).floor
    assert got is not None and fit.boxes == 12
    err = cal.floor_error(got, truth.floor, truth, 4.0)
    assert err.size > 500
    assert float(np.sqrt(np.mean(err**2))) < 0.02  # 2 cm RMS
    assert err.max() < 0.05  # every floor point within 4 m within one cell
    assert fit.rms_m < 0.03
    assert abs(fit.roll_deg) < 2.0  # the homography sees no roll


def test_profile_counts(tmp_path: Path) -> None:
    out = tmp_path / "p.npz"
    rep = cs.calibrate_profile(
        SAMPLES / "calib_profile.mcap", SAMPLES / "calib_profile.truth.yaml", "laser", out, images=5
    )
    assert rep.free > rep.occupied > 0
    assert 0 < rep.empty_bins < 20**3
    pf = load_profile(out)
    assert pf.histogram.f.sum() == rep.free and pf.gaussian is not None
    assert pf.gaussian.h_r == pytest.approx(0.61, abs=0.03)  # the blue-grey carpet


def test_cli_distortion(tmp_path: Path) -> None:
    from occfuse.cli.calibrate import calibrate

    out = tmp_path / "camera.yaml"
    res = CliRunner().invoke(
        calibrate, ["distortion", str(SAMPLES / "calib_pattern.png"), "-o", str(out), "--json"]
    )
    assert res.exit_code == 0, res.output
    assert '"rms_after_px"' in res.output and out.exists()
    res = CliRunner().invoke(
        calibrate, ["distortion", str(SAMPLES / "calib_pattern.png"), "-o", str(out)]
    )
    assert res.exit_code != 0  # no --overwrite
