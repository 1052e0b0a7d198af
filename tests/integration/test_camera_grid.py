"""The camera grid on the sample logs: low boxes, obstacle borders, profiles, build-grid hook."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from occfuse.core.evaluation import grid_quality
from occfuse.core.grid import Grid
from occfuse.core.mapping import LogOddsMap
from occfuse.io.camera_files import load_camera, parse_camera, save_camera
from occfuse.io.grids import load_npz
from occfuse.io.logs import LogReader
from occfuse.stages import calibrate as cal
from occfuse.stages import camera as cs
from occfuse.stages.build_config import BuildConfig, GridSection
from occfuse.stages.build_grid import CameraInputs, build_grid
from occfuse.types import Image

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def _config(name: str) -> BuildConfig:
    spec = load_npz(SAMPLES / f"{name}.pattern.npz").spec
    x0, y0, x1, y1 = spec.extent
    return BuildConfig(grid=GridSection(spec.resolution_m, spec.origin_m, (x1 - x0, y1 - y0)))


def _grid(
    name: str, profile: str = "gaussian", debug_dir: Path | None = None, debug_frame: int = 0
) -> Grid:
    truth = SAMPLES / f"{name}.truth.yaml"
    camera = CameraInputs(truth, profile, debug_frame if debug_dir is not None else None)
    result = build_grid(SAMPLES / f"{name}.mcap", ["camera"], _config(name), camera=camera)
    if debug_dir is not None:
        cs.write_debug_images(debug_dir, result.debug_images)
    return result.grid


def _f1(name: str, grid: Grid) -> float:
    pattern = load_npz(SAMPLES / f"{name}.pattern.npz")
    return grid_quality(grid.occupancy, pattern.occupancy, tol=2).f1


@pytest.fixture(scope="module")
def low(tmp_path_factory: pytest.TempPathFactory) -> tuple[Grid, Path]:
    d = tmp_path_factory.mktemp("debug")
    return _grid("low_obstacles", debug_dir=d, debug_frame=10), d


@pytest.fixture(scope="module")
def profiles(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("prof") / "profile.npz"
    cal.calibrate_profile(
        SAMPLES / "calib_profile.mcap",
        SAMPLES / "calib_profile.truth.yaml",
        str(SAMPLES / "calib_profile.pattern.yaml"),
        out,
        images=30,
    )
    return out


@pytest.mark.slow
def test_low_boxes_are_in_the_camera_grid(low: tuple[Grid, Path]) -> None:
    grid, _ = low
    assert _f1("low_obstacles", grid) >= 0.75
    world = yaml.safe_load(
        (
            Path(__file__).resolve().parents[2] / "configs" / "worlds" / "low_obstacles.yaml"
        ).read_text()
    )
    boxes = [o for o in world.get("obstacles", []) if o.get("height", 1) < 0.3]
    if not boxes:
        boxes = [
            {"polygon": [[1.5, 1.8], [2.0, 1.8], [2.0, 2.2], [1.5, 2.2]]},
            {"polygon": [[3.8, 1.4], [4.2, 1.4], [4.2, 1.8], [3.8, 1.8]]},
        ]
    for box in boxes:
        poly = np.array(box["polygon"], float)
        lo, hi = poly.min(0) - 0.1, poly.max(0) + 0.1
        (r0, c0), (r1, c1) = (grid.spec.world_to_cell(*lo), grid.spec.world_to_cell(*hi))
        window = grid.occupancy[int(r0) : int(r1) + 1, int(c0) : int(c1) + 1]
        assert (window > 0.65).sum() >= 10, box  # the box's visible border is occupied


@pytest.mark.slow
def test_normal_matches_the_obstacle_borders() -> None:
    assert _f1("normal", _grid("normal")) >= 0.75


@pytest.mark.slow
def test_debug_images(low: tuple[Grid, Path]) -> None:
    _, d = low
    for name in ("undistorted", "birdseye", "cells", "postprocessed"):
        assert (d / f"{name}.png").stat().st_size > 100


@pytest.mark.slow
def test_histogram_beats_gaussian_on_the_floor_coloured_crate(profiles: Path) -> None:
    f1_gauss = _f1("calib_profile", _grid("calib_profile", "gaussian"))
    f1_hist = _f1("calib_profile", _grid("calib_profile", str(profiles)))
    assert f1_hist > f1_gauss


def test_integrator_for_build_grid() -> None:
    reader = LogReader(SAMPLES / "low_obstacles.mcap")
    from occfuse.stages.poses import read_poses

    track = read_poses(reader, "/pose")
    spec = load_npz(SAMPLES / "low_obstacles.pattern.npz").spec
    out = LogOddsMap(spec)
    cam = cs.integrate_camera(reader, track, out, SAMPLES / "low_obstacles.truth.yaml")
    for i, (_, msg) in enumerate(reader.read(cam.topic)):
        if isinstance(msg, Image) and i < 20:
            cam.image(msg)
    assert cam.health.used == 20 and (out.logodds != 0).sum() > 1000


def test_camera_yaml_round_trip_and_standard_calibration(tmp_path: Path) -> None:
    truth = cs.camera_geometry(SAMPLES / "normal.truth.yaml")
    cf = load_camera(SAMPLES / "normal.truth.yaml")
    save_camera(tmp_path / "c.yaml", cf)
    again = load_camera(tmp_path / "c.yaml").geometry()
    assert again == truth
    t = yaml.safe_load((SAMPLES / "normal.truth.yaml").read_text())["camera"]
    ros = {
        "image_width": 320,
        "image_height": 240,
        "camera_matrix": {
            "rows": 3,
            "cols": 3,
            "data": [t["fx"], 0, t["cx"], 0, t["fy"], t["cy"], 0, 0, 1],
        },
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": t["plumb_bob"]},
        "mount": {"x": 0.1, "y": 0.0, "z": 0.75, "yaw": 0.0, "pitch_deg": 30.0},
    }
    std = parse_camera(ros).geometry()
    uv = np.array([[10.0, 230.0], [160.0, 120.0], [300.0, 100.0], [40.0, 60.0]])
    a, _ = truth.pixel_to_base(uv)
    b, _ = std.pixel_to_base(uv)
    assert np.abs(a - b).max() < 0.02
    # intrinsics from the log's CameraInfo, mount from /tf_static
    info = cs.camera_geometry(
        parse_camera({"camera": {"distortion": "camera_info"}}), LogReader(SAMPLES / "normal.mcap")
    )
    c, _ = info.pixel_to_base(uv)
    assert np.abs(a - c).max() < 0.02


def test_images_the_calibration_cannot_take_are_one_line_errors_naming_the_log() -> None:
    """A taller image (a re-configured camera) crashed in a reshape; a yuv422 one said only
    "unsupported raw image encoding"; both now name the log, the topic and what to do."""
    from occfuse.errors import LogFormatError
    from occfuse.stages.poses import read_poses

    log = SAMPLES / "low_obstacles.mcap"
    reader = LogReader(log)
    track = read_poses(reader, "/pose")
    out = LogOddsMap(load_npz(SAMPLES / "low_obstacles.pattern.npz").spec)
    cam = cs.integrate_camera(reader, track, out, SAMPLES / "low_obstacles.truth.yaml")
    stamps = iter(int(t) for t in track.stamps_ns[5:])  # (one stamp each: none is a repeat)
    for size, msg in [
        ((320, 256), "is 320x256 px, the camera calibration is for 320x240 px"),
        ((640, 480), "is 640x480 px, the camera calibration is for 320x240 px"),
        ((320, 200), "is 320x200 px, the camera calibration is for 320x240 px"),
    ]:
        w, h = size
        img = Image(next(stamps), "camera", "bgr8", bytes(w * h * 3), w, h, w * 3)
        with pytest.raises(LogFormatError) as err:
            cam.image(img)
        assert msg in str(err.value) and str(log) in str(err.value), err.value
    yuv = Image(next(stamps), "camera", "yuv422", bytes(320 * 240 * 2), 320, 240, 640)
    with pytest.raises(LogFormatError) as err:
        cam.image(yuv)
    assert "unsupported raw image encoding 'yuv422' on " in str(err.value)
    assert "image_transport" in str(err.value) and str(log) in str(err.value)


def test_a_camera_info_without_focal_length_is_named() -> None:
    """An uncalibrated driver publishes K all zeros: a ZeroDivisionError before."""
    from occfuse.errors import LogFormatError
    from occfuse.types import CameraInfo

    class Reader:  # the one CameraInfo the camera file asks the log for
        path = Path("cam.mcap")

        def select_topic(self, kind: str, name: str | None = None) -> str:
            return "/camera/camera_info"

        def read(self, topic: str):  # type: ignore[no-untyped-def]
            yield (
                topic,
                CameraInfo(1, "camera", 320, 240, "plumb_bob", np.zeros(5), np.zeros((3, 3))),
            )

    with pytest.raises(LogFormatError, match="the log's CameraInfo has no focal length"):
        cs.camera_file(parse_camera({"camera": {"distortion": "camera_info"}}), Reader())  # type: ignore[arg-type]

    class Kannala(Reader):  # a model occfuse has no formula for: not read as plumb_bob
        def read(self, topic: str):  # type: ignore[no-untyped-def]
            k = np.array([[200.0, 0, 160], [0, 200.0, 120], [0, 0, 1]])
            yield topic, CameraInfo(1, "camera", 320, 240, "kannala_brandt", np.zeros(4), k)

    with pytest.raises(LogFormatError, match="distortion model 'kannala_brandt', not one"):
        cs.camera_file(parse_camera({"camera": {"distortion": "camera_info"}}), Kannala())  # type: ignore[arg-type]


def test_a_repeated_frame_counts_once_and_grey_frames_are_warned_of(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """A log that holds every image twice (same stamp) changed the grid; grey images under a
    colour profile made every beam stop at its first cell without a word."""
    import cv2

    from occfuse.stages.poses import read_poses

    reader = LogReader(SAMPLES / "low_obstacles.mcap")
    track = read_poses(reader, "/pose")
    spec = load_npz(SAMPLES / "low_obstacles.pattern.npz").spec
    frames = [m for i, (_, m) in enumerate(reader.read("/camera/image/compressed")) if i < 6]
    once, twice = LogOddsMap(spec), LogOddsMap(spec)
    for out, copies in ((once, 1), (twice, 2)):
        cam = cs.integrate_camera(reader, track, out, SAMPLES / "low_obstacles.truth.yaml")
        for msg in frames:
            for _ in range(copies):
                cam.image(msg)
        assert cam.health.used == 6 and cam.health.skipped == 6 * (copies - 1)
    assert np.array_equal(once.logodds, twice.logodds)
    assert "have no colour" not in caplog.text
    cam = cs.integrate_camera(reader, track, LogOddsMap(spec), SAMPLES / "low_obstacles.truth.yaml")
    grey = cv2.cvtColor(cv2.cvtColor(frames[0].bgr, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
    ok, png = cv2.imencode(".png", grey)
    assert ok
    with caplog.at_level("WARNING"):
        cam.image(Image(frames[0].stamp_ns, "camera", "png", png.tobytes()))
    assert "have no colour (mono or grey)" in caplog.text
