"""build-grid on the sample logs, measured on the cells against the pattern grids."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.core.evaluation import grid_quality
from occfuse.core.grid import Grid, align_to
from occfuse.core.sensors.footprint import FootprintParams
from occfuse.io.grids import load_grid
from occfuse.io.log_writer import LogWriter, yaw_quaternion
from occfuse.stages.build_config import BuildConfig
from occfuse.stages.build_grid import build_grid
from occfuse.types import LaserScan, PoseStamped, RangeReading, Transform

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
BOXES = [(1.5, 1.8, 2.0, 2.2), (3.8, 1.4, 4.2, 1.8)]


@pytest.fixture(scope="module")
def grids() -> dict[str, Grid]:
    out = {}
    for name, log, sensors, filt in [
        ("normal_laser", "normal", ["laser"], False),
        ("low_laser", "low_obstacles", ["laser"], False),
        ("low_sonar", "low_obstacles", ["sonar"], False),
        ("low_one_filtered", "low_obstacles", ["sonar", "laser"], True),
        ("door_sonar", "doorway", ["sonar"], False),
        ("door_one_filtered", "doorway", ["sonar", "laser"], True),
    ]:
        grid = build_grid(SAMPLES / f"{log}.mcap", sensors, filter_sonar=filt).grid
        pattern = load_grid(SAMPLES / f"{log}.pattern.npz")
        out[name] = align_to(grid, pattern.spec)
    no_footprint = BuildConfig(footprint=FootprintParams(enabled=False))
    grid = build_grid(SAMPLES / "doorway.mcap", ["sonar"], no_footprint).grid
    out["door_sonar_alone"] = align_to(grid, load_grid(SAMPLES / "doorway.pattern.npz").spec)
    return out


def region(grid: Grid, x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    xs = np.arange(x0 + 0.025, x1, 0.05)
    ys = np.arange(y0 + 0.025, y1, 0.05)
    gx, gy = np.meshgrid(xs, ys)
    r, c = grid.spec.world_to_cell(gx.ravel(), gy.ravel())
    return grid.occupancy[r, c].reshape(gx.shape)


def passable_door_columns(grid: Grid) -> int:
    """Columns across the 1 m door (x 2.55..3.45) free of obstacles from y 4.3 to 4.7."""
    door = region(grid, 2.55, 4.3, 3.45, 4.7)
    return int((door < 0.5).all(axis=0).sum())


@pytest.mark.slow
def test_laser_grid_matches_the_pattern_on_normal(grids: dict[str, Grid]) -> None:
    pattern = load_grid(SAMPLES / "normal.pattern.npz")
    q = grid_quality(grids["normal_laser"].occupancy, pattern.occupancy, tol=1)
    assert q.f1 >= 0.9
    assert q.free_agreement >= 0.95  # pattern-free cells the laser saw are free
    assert q.precision >= 0.98


@pytest.mark.slow
def test_laser_misses_the_low_boxes_and_the_sonar_has_them(grids: dict[str, Grid]) -> None:
    for x0, y0, x1, y1 in BOXES:
        around = (x0 - 0.1, y0 - 0.1, x1 + 0.1, y1 + 0.1)
        assert (region(grids["low_laser"], *around) > 0.65).sum() == 0
        assert (region(grids["low_laser"], *around) < 0.35).mean() > 0.8  # it calls them free
        assert (region(grids["low_sonar"], *around) > 0.65).sum() >= 20


@pytest.mark.slow
def test_filtered_one_grid_keeps_the_low_boxes(grids: dict[str, Grid]) -> None:
    for x0, y0, x1, y1 in BOXES:
        around = (x0 - 0.05, y0 - 0.05, x1 + 0.05, y1 + 0.05)
        assert (region(grids["low_one_filtered"], *around) > 0.65).sum() >= 3


@pytest.mark.slow
def test_raw_sonar_closes_the_door_and_filtered_sonar_laser_opens_it(
    grids: dict[str, Grid],
) -> None:
    assert passable_door_columns(grids["door_sonar_alone"]) == 0  # the sonar's own evidence
    # the robot's footprint opens only the corridor it drove (0.4 m: 8 or 9 columns of 18)
    assert passable_door_columns(grids["door_sonar"]) <= 9
    assert passable_door_columns(grids["door_one_filtered"]) >= 15  # of 18


def test_build_grid_cli_writes_every_format_with_provenance(tmp_path: Path) -> None:
    out = tmp_path / "g.npz"
    args = [
        "build-grid",
        str(SAMPLES / "normal.mcap"),
        "--sensor",
        "laser",
        "-o",
        str(out),
        "--png",
        str(tmp_path / "g.png"),
        "--map-yaml",
        str(tmp_path / "map.yaml"),
        "--mcap-out",
        str(tmp_path / "g.mcap"),
        "--resolution",
        "0.1",
        "--json",
    ]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    health = json.loads(result.stdout)["health"]["laser"]
    assert health["used"] > 0 and health["pose_gap"] == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["g.mcap", "g.npz", "g.png", "g.yaml", "map.pgm", "map.yaml"]
    grid = load_grid(out)
    assert grid.spec.resolution_m == pytest.approx(0.1)
    meta = grid.meta
    assert meta["sensors"] == ["laser"] and meta["method"] == "one-grid"
    assert len(meta["inputs"][0]["sha256"]) == 64
    assert meta["config"]["grid"]["resolution"] == 0.1
    again = CliRunner().invoke(cli, args)
    assert again.exit_code == 2 and "--overwrite" in again.stderr


@pytest.mark.parametrize(
    ("extra", "config", "message"),
    [
        (
            ["--sensor", "sonar", "--sensor", "laser"],
            "laser: {modle: {}}\n",
            "unknown key laser.modle",
        ),
        (["--sensor", "laser"], "laser: {topic: /nope}\n", "topic /nope not found"),
        (["--sensor", "laser"], "grid: {resolution: fine}\n", "grid.resolution: expected float"),
        (["--sensor", "laser", "--filter-sonar-with-laser"], None, "needs --sensor sonar"),
    ],
)
def test_build_grid_usage_errors_are_one_line(
    tmp_path: Path, extra: list[str], config: str | None, message: str
) -> None:
    args = ["build-grid", str(SAMPLES / "normal.mcap"), *extra, "-o", str(tmp_path / "g.npz")]
    if config is not None:
        (tmp_path / "c.yaml").write_text(config)
        args += ["-c", str(tmp_path / "c.yaml")]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 2
    assert message in result.stderr and result.stderr.count("\n") == 1
    assert not (tmp_path / "g.npz").exists()


S = 1_000_000_000  # ns a second
FLAT = np.full(8, 2.0, np.float32)  # eight beams, all at 2 m


def write_mounts(w: LogWriter, laser: tuple[float, float, float] = (0.0, 0.0, 0.3)) -> None:
    """/tf_static: the laser (at ``laser``) and sonar_0 on base_link."""
    w.write_transforms(
        "/tf_static",
        [
            Transform(0, "base_link", "laser", laser, yaw_quaternion(0.0), True),
            Transform(0, "base_link", "sonar_0", (0.0, 0.0, 0.2), yaw_quaternion(0.0), True),
        ],
        0,
    )


def write_poses(w: LogWriter, n: int, replace: dict[int, tuple | None] | None = None) -> None:
    """Poses every 0.1 s along x at 0.1 m a step; ``replace[i]`` is ``(position, quaternion)``
    instead, or ``None`` for no pose at step ``i``."""
    for i in range(n):
        pose = (replace or {}).get(i, ((0.1 * i, 0.0, 0.0), yaw_quaternion(0.0)))
        if pose is not None:
            w.write_pose("/pose", PoseStamped(i * S // 10, "map", *pose))


def scan(
    i: int, ranges: np.ndarray = FLAT, angle_min: float = -0.4, step: float = 0.1
) -> LaserScan:
    """The scan at step ``i`` (0.1 s apart)."""
    return LaserScan(i * S // 10, "laser", angle_min, step, 0.05, 8.0, ranges)


def write_bad_log(path: Path) -> None:
    """A log whose laser ranges hold NaN, inf, negative values, with a gap in the poses."""
    with LogWriter(path) as w:
        write_mounts(w)
        write_poses(w, 20, dict.fromkeys(range(8, 14)))  # the pose gap
        r = np.array([2.0, np.nan, np.inf, -1.0, 0.0, 30.0, -np.inf, 1.0], np.float32)
        for i in range(20):
            w.write_scan("/scan", scan(i, r))
            for value in (1.5, math.nan, -2.0, math.inf, 10.0):
                w.write_range(
                    "/sonar",
                    RangeReading(i * S // 10, "sonar_0", value, 0.15, 10.0, math.radians(27.0)),
                )


def test_bad_readings_and_pose_gaps_are_counted_not_raised(tmp_path: Path) -> None:
    log = tmp_path / "bad.mcap"
    write_bad_log(log)
    result = build_grid(log, ["laser", "sonar"], BuildConfig())
    laser = result.health["laser"].as_dict()
    sonar = result.health["sonar"].as_dict()
    # poses at 0.0-0.7 and 1.4-1.9 s: of the readings at 0.8-1.3 s only those at 1.0 and 1.1 s
    # lie farther than the 0.2 s gap from every pose
    placed = 18
    assert laser["messages"] == 20 and laser["pose_gap"] == 2 * 8
    assert laser["used"] == placed * 2  # 2.0 and 1.0
    assert laser["max_range"] == placed * 2  # inf and 30.0
    assert laser["invalid"] == placed * 4  # nan, -1, 0, -inf
    assert sonar["pose_gap"] == 2 * 5 and sonar["used"] == placed
    assert sonar["max_range"] == placed * 2 and sonar["invalid"] == placed * 2
    assert np.isfinite(result.grid.occupancy).all()


def write_corrupt_log(path: Path) -> None:
    """Ten scans (every third with a NaN angle_min, every third with an infinite increment) and
    ten sonar triples (fields of view 27 degrees, NaN and 0), with poses throughout."""
    with LogWriter(path) as w:
        write_mounts(w)
        write_poses(w, 10)
        for i in range(10):
            a_min, step = [(-0.4, 0.1), (math.nan, 0.1), (-0.4, math.inf)][i % 3]
            w.write_scan("/scan", scan(i, angle_min=a_min, step=step))
            for fov in (math.radians(27.0), math.nan, 0.0):
                w.write_range("/sonar", RangeReading(i * S // 10, "sonar_0", 1.5, 0.15, 10.0, fov))


def test_corrupt_scan_angles_and_sonar_fields_of_view_are_counted(tmp_path: Path) -> None:
    """A LaserScan with a NaN angle_min or an infinite increment, a Range with a NaN or zero
    field of view: invalid readings in the health, through the sonar filter too."""
    log = tmp_path / "corrupt.mcap"
    write_corrupt_log(log)
    out = tmp_path / "g.npz"
    result = CliRunner().invoke(
        cli,
        [
            "build-grid",
            str(log),
            "--sensor",
            "sonar",
            "--sensor",
            "laser",
            "--filter-sonar-with-laser",
            "-o",
            str(out),
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    health = load_grid(out).meta["health"]
    good_scans = 4  # i = 0, 3, 6, 9
    assert health["laser"]["used"] == 8 * good_scans
    assert health["laser"]["invalid"] == 8 * (10 - good_scans)
    assert (health["sonar"]["used"], health["sonar"]["invalid"]) == (10, 2 * 10)
    assert health["sonar"]["filter"] == {"kept": 10, "removed": 0}  # the sane ones, checked


def test_corrupt_poses_are_skipped_and_counted(tmp_path: Path) -> None:
    """NaN or infinite poses (a localiser that lost track) do not fail the build: skipped, with
    a warning; the readings beside them use the good neighbours or fall in a pose gap."""
    log = tmp_path / "poses.mcap"
    with LogWriter(log) as w:
        write_mounts(w)
        write_poses(
            w,
            20,
            {
                5: ((math.nan, 0.0, 0.0), yaw_quaternion(0.0)),
                6: ((0.6, 0.0, 0.0), (0.0, 0.0, math.inf, 1.0)),
            },
        )
        for i in range(20):
            w.write_scan("/scan", scan(i))
    out = tmp_path / "g.npz"
    result = CliRunner().invoke(cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "2 pose(s) on /pose with NaN or infinite values or a zero quaternion skipped" in (
        result.stderr
    )
    health = load_grid(out).meta["health"]["laser"]
    # the scans at 0.5 and 0.6 s lie 0.1 s from the good poses at 0.4 and 0.7 s (gap 0.2 s)
    assert health["used"] == 20 * 8 and health["pose_gap"] == 0
    assert np.isfinite(load_grid(out).occupancy).all()
    # every pose corrupt: a one-line error naming the topic
    with LogWriter(tmp_path / "all.mcap") as w:
        write_poses(w, 1, {0: ((math.nan, 0.0, 0.0), yaw_quaternion(0.0))})
        w.write_scan("/scan", scan(0))
    result = CliRunner().invoke(
        cli,
        [
            "build-grid",
            str(tmp_path / "all.mcap"),
            "--sensor",
            "laser",
            "-o",
            str(tmp_path / "x.npz"),
        ],
    )
    assert result.exit_code == 1 and "pose topic /pose has no finite pose" in result.stderr


def test_quaternions_of_any_length_are_one_rotation_and_a_zero_one_none(tmp_path: Path) -> None:
    """tf2 normalises: a pose or mount quaternion scaled by k is the same rotation (the yaw of
    1 - 2 (y² + z²) was 18 degrees for 90 scaled by 0.5); a zero quaternion is no pose."""
    grids = []
    for k in (1.0, 0.5, 2.0):
        q = tuple(k * v for v in yaw_quaternion(math.radians(30.0)))
        mount = tuple(k * v for v in yaw_quaternion(math.radians(-20.0)))
        log = tmp_path / f"k{k}.mcap"
        with LogWriter(log) as w:
            w.write_transforms(
                "/tf_static", [Transform(0, "base_link", "laser", (0.1, 0.0, 0.3), mount, True)], 0
            )
            write_poses(
                w,
                20,
                {i: ((0.1 * i, 0.0, 0.0), q) for i in range(20)}
                | {7: ((0.7, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))},
            )
            for i in range(20):
                w.write_scan("/scan", scan(i))
        out = tmp_path / f"k{k}.npz"
        result = CliRunner().invoke(
            cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)]
        )
        assert result.exit_code == 0, result.output
        assert "1 pose(s) on /pose with NaN or infinite values or a zero quaternion skipped" in (
            result.stderr
        )
        grids.append(load_grid(out).occupancy)
    np.testing.assert_allclose(grids[1], grids[0], atol=1e-5)
    np.testing.assert_allclose(grids[2], grids[0], atol=1e-5)


def test_frame_ids_with_a_leading_slash_name_the_same_frames(tmp_path: Path) -> None:
    """tf2 drops one leading slash: a tf1-era tree (/map -> /odom -> /base_link -> /laser) with
    scans stamped "laser", or the reverse, maps as the same log without slashes."""
    grids = []
    for tf_slash, scan_slash in (("", ""), ("/", ""), ("", "/"), ("/", "/")):
        log = tmp_path / f"s{len(grids)}.mcap"
        with LogWriter(log) as w:
            f = tf_slash
            w.write_transforms(
                "/tf_static",
                [
                    Transform(
                        0, f + "base_link", f + "laser", (0.1, 0.0, 0.3), yaw_quaternion(0.0), True
                    )
                ],
                0,
            )
            for i in range(20):
                t = i * S // 10
                w.write_transforms(
                    "/tf",
                    [
                        Transform(t, f + "map", f + "odom", (0.0, 0.0, 0.0), yaw_quaternion(0.0)),
                        Transform(
                            t, f + "odom", f + "base_link", (0.1 * i, 0.0, 0.0), yaw_quaternion(0.0)
                        ),
                    ],
                    t,
                )
                sc = scan(i)
                w.write_scan("/scan", dataclasses.replace(sc, frame_id=scan_slash + "laser"))
        out = tmp_path / f"s{len(grids)}.npz"
        result = CliRunner().invoke(
            cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)]
        )
        assert result.exit_code == 0, result.output
        health = load_grid(out).meta["health"]["laser"]
        assert health["used"] == 20 * 8
        grids.append(load_grid(out).occupancy)
    for g in grids[1:]:
        assert np.array_equal(g, grids[0])
    # the frames given on the command line are named as tf2 names them too
    args = ["--pose-source", "tf", "--fixed-frame", "/map", "--base-frame", "/base_link"]
    out = tmp_path / "cli.npz"
    result = CliRunner().invoke(
        cli, ["build-grid", str(tmp_path / "s1.mcap"), "--sensor", "laser", *args, "-o", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert np.array_equal(load_grid(out).occupancy, grids[0])


def _nav2_log(path: Path, pose_topics: dict[str, list[int]]) -> None:
    """A log as `ros2 bag record -a` writes it on a Nav2 robot: TF map -> odom -> base_link
    along x (the truth), scans at 10 Hz, and pose topics ``name: [steps]`` whose poses lie 1 m
    off the truth (so that a grid built from them differs)."""
    with LogWriter(path) as w:
        write_mounts(w)
        for i in range(20):
            t = i * S // 10
            w.write_transforms(
                "/tf",
                [
                    Transform(t, "map", "odom", (0.0, 0.0, 0.0), yaw_quaternion(0.0)),
                    Transform(t, "odom", "base_link", (0.1 * i, 0.0, 0.0), yaw_quaternion(0.0)),
                ],
                t,
            )
            for name, steps in pose_topics.items():
                if i in steps:
                    pose = PoseStamped(t, "map", (0.1 * i - 1.0, 0.0, 0.0), yaw_quaternion(0.0))
                    w.write_pose(name, pose)
            w.write_scan("/scan", scan(i))


def test_auto_poses_take_the_tf_tree_over_commands_and_sparse_pose_topics(
    tmp_path: Path,
) -> None:
    """RViz's /goal_pose or /initialpose is a command, not the robot's pose; a localiser's TF
    map -> base_link (REP 105) comes before a pose topic such as a sparse /amcl_pose."""
    args = ["--sensor", "laser", "-o"]
    ref = tmp_path / "ref.npz"
    _nav2_log(tmp_path / "ref.mcap", {})
    r = CliRunner().invoke(cli, ["build-grid", str(tmp_path / "ref.mcap"), *args, str(ref)])
    assert r.exit_code == 0, r.output
    for k, topics in enumerate(
        (
            {"/goal_pose": [3]},
            {"/initialpose": [0], "/move_base_simple/goal": [5]},
            {"/amcl_pose": [0, 10]},
        )
    ):
        log, out = tmp_path / f"nav{k}.mcap", tmp_path / f"nav{k}.npz"
        _nav2_log(log, topics)
        info = CliRunner().invoke(cli, ["info", str(log), "--json"])
        assert json.loads(info.stdout)["pose_source"]["source"] == "tf", topics
        r = CliRunner().invoke(cli, ["build-grid", str(log), *args, str(out)])
        assert r.exit_code == 0, r.output
        assert np.array_equal(load_grid(out).occupancy, load_grid(ref).occupancy), topics
        assert load_grid(out).meta["health"]["laser"]["pose_gap"] == 0


def test_a_pose_source_that_misses_most_readings_is_warned_of(tmp_path: Path) -> None:
    log = tmp_path / "sparse.mcap"
    with LogWriter(log) as w:
        write_mounts(w)
        write_poses(w, 20, {i: None for i in range(20) if i % 10})  # a pose every 1 s
        for i in range(20):
            w.write_scan("/scan", scan(i))
    out = tmp_path / "g.npz"
    r = CliRunner().invoke(cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)])
    assert r.exit_code == 0, r.output
    health = load_grid(out).meta["health"]["laser"]
    assert health["pose_gap"] == 8 * 12  # the scans 0.2 s or more from a pose
    assert "96 of 160 laser (/scan) readings (60 %) have no pose within poses.max_gap" in (r.stderr)


def _two_lasers(path: Path, names: tuple[str, str]) -> None:
    """A front laser (frame laser_front, facing +x) and a rear one (laser_rear, facing -x) on
    ``names``, each seeing a wall 2 m away, the robot standing at the origin."""
    with LogWriter(path) as w:
        w.write_transforms(
            "/tf_static",
            [
                Transform(
                    0, "base_link", "laser_front", (0.0, 0.0, 0.3), yaw_quaternion(0.0), True
                ),
                Transform(
                    0, "base_link", "laser_rear", (0.0, 0.0, 0.3), yaw_quaternion(math.pi), True
                ),
            ],
            0,
        )
        write_poses(w, 10, {i: ((0.0, 0.0, 0.0), yaw_quaternion(0.0)) for i in range(10)})
        for i in range(10):
            for name, frame in zip(names, ("laser_front", "laser_rear"), strict=True):
                sc = dataclasses.replace(scan(i), frame_id=frame)
                w.write_scan(name, sc)


def test_every_laser_is_mapped_unless_scan_is_there_or_the_config_names_them(
    tmp_path: Path,
) -> None:
    def build(log: Path, config: str | None = None) -> tuple[np.ndarray, str, Grid]:
        out = tmp_path / f"{log.stem}{len(list(tmp_path.glob('*.npz')))}.npz"
        args = ["build-grid", str(log), "--sensor", "laser", "-o", str(out)]
        if config is not None:
            cfg = tmp_path / "c.yaml"
            cfg.write_text(config)
            args += ["-c", str(cfg)]
        r = CliRunner().invoke(cli, args)
        assert r.exit_code == 0, r.output
        g = load_grid(out)
        return g.occupancy, r.stderr, g

    def walls(g: Grid) -> tuple[float, float]:
        r, c = g.spec.world_to_cell(np.array([2.0, -2.0]), np.array([0.0, 0.0]))
        return float(g.occupancy[r[0], c[0]]), float(g.occupancy[r[1], c[1]])

    _two_lasers(tmp_path / "fr.mcap", ("/scan_front", "/scan_rear"))
    _, err, g = build(tmp_path / "fr.mcap")
    front, rear = walls(g)
    assert front > 0.6 and rear > 0.6, (front, rear)  # both walls
    assert g.meta["topics"]["laser"] == "/scan_front, /scan_rear"
    assert g.meta["health"]["laser"]["messages"] == 20 and "not mapped" not in err
    info = CliRunner().invoke(cli, ["info", str(tmp_path / "fr.mcap"), "--json"])
    assert all(m["read"] for m in json.loads(info.stdout)["mounts"])
    # /scan is the laser when the log has it: the other is warned of, and the config adds it
    _two_lasers(tmp_path / "sr.mcap", ("/scan", "/scan_rear"))
    _, err, g = build(tmp_path / "sr.mcap")
    front, rear = walls(g)
    assert front > 0.6 and rear == 0.5
    assert "laser topic(s) /scan_rear not mapped (give laser.topic a list" in err
    info = CliRunner().invoke(cli, ["info", str(tmp_path / "sr.mcap")])
    assert (
        "(/scan_rear): x 0.000 y 0.000 yaw -180.00 deg (not read unless the config names it)"
        in (info.stdout)
    )
    _, err, g = build(tmp_path / "sr.mcap", "laser:\n  topic: [/scan, /scan_rear]\n")
    assert min(walls(g)) > 0.6 and "not mapped" not in err
    # one mount for two lasers cannot be right
    cfg = tmp_path / "m.yaml"
    cfg.write_text("laser:\n  mount: {x: 0.0, y: 0.0, yaw: 0.0}\n")
    r = CliRunner().invoke(
        cli,
        [
            "build-grid",
            str(tmp_path / "fr.mcap"),
            "--sensor",
            "laser",
            "-c",
            str(cfg),
            "-o",
            str(tmp_path / "m.npz"),
        ],
    )
    assert r.exit_code == 2 and "laser.mount is one mount, for 2 laser topics" in r.stderr
    assert not (tmp_path / "m.npz").exists()


def test_one_range_topic_per_transducer_maps_them_all(tmp_path: Path) -> None:
    """ROS 2 drivers and Nav2's range layer publish one sensor_msgs/Range topic per sonar."""
    log = tmp_path / "ring.mcap"
    with LogWriter(log) as w:
        w.write_transforms(
            "/tf_static",
            [
                Transform(0, "base_link", f"sonar_{k}", (0.0, 0.0, 0.2), yaw_quaternion(yaw), True)
                for k, yaw in enumerate((0.0, math.pi))
            ],
            0,
        )
        write_poses(w, 10, {i: ((0.0, 0.0, 0.0), yaw_quaternion(0.0)) for i in range(10)})
        for i in range(10):
            for k in range(2):
                reading = RangeReading(i * S // 10, f"sonar_{k}", 2.0, 0.15, 10.0, math.radians(27))
                w.write_range(f"/sonar/sonar_{k}", reading)
    out = tmp_path / "g.npz"
    r = CliRunner().invoke(cli, ["build-grid", str(log), "--sensor", "sonar", "-o", str(out)])
    assert r.exit_code == 0, r.output
    g = load_grid(out)
    assert g.meta["health"]["sonar"]["used"] == 20
    rows, cols = g.spec.world_to_cell(np.array([2.0, -2.0]), np.array([0.0, 0.0]))
    assert (g.occupancy[rows, cols] > 0.55).all()  # the arcs ahead and behind


def test_hits_beyond_the_grid_are_counted_and_warned_of(tmp_path: Path) -> None:
    """A wall 10 m from a robot standing still lies beyond the default grid (the poses plus
    extent_range 8 m): the hits are counted as such, and the warning says what to set."""
    log = tmp_path / "hall.mcap"
    with LogWriter(log) as w:
        write_mounts(w)
        write_poses(w, 5, {i: ((0.0, 0.0, 0.0), yaw_quaternion(0.0)) for i in range(5)})
        for i in range(5):
            w.write_scan(
                "/scan",
                LaserScan(
                    i * S // 10, "laser", -0.4, 0.1, 0.05, 30.0, np.full(8, 10.0, np.float32)
                ),
            )
    out = tmp_path / "g.npz"
    r = CliRunner().invoke(cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)])
    assert r.exit_code == 0, r.output
    h = load_grid(out).meta["health"]["laser"]
    assert (h["used"], h["outside"]) == (40, 40)
    assert "40 of 40 laser (/scan) hits lie beyond the grid" in r.stderr
    assert "40 hits beyond the grid" in r.stderr
    cfg = tmp_path / "c.yaml"
    cfg.write_text("grid:\n  extent_range: 12.0\n")
    r = CliRunner().invoke(
        cli,
        [
            "build-grid",
            str(log),
            "--sensor",
            "laser",
            "-c",
            str(cfg),
            "-o",
            str(tmp_path / "h.npz"),
        ],
    )
    assert r.exit_code == 0 and "beyond the grid" not in r.stderr
    g = load_grid(tmp_path / "h.npz")
    assert "outside" not in g.meta["health"]["laser"]
    rr, cc = g.spec.world_to_cell(np.array([10.0 + 0.01]), np.array([0.0]))
    assert g.occupancy[rr[0], cc[0]] > 0.6


def test_a_range_sensor_without_a_field_of_view_is_named_with_the_fix(tmp_path: Path) -> None:
    """An infrared Range driver that leaves field_of_view at 0: every reading is unusable, and
    the error says why and what to set (it said to check the range limits)."""
    log = tmp_path / "ir.mcap"
    with LogWriter(log) as w:
        write_mounts(w)
        write_poses(w, 10)
        for i in range(10):
            w.write_range("/sonar", RangeReading(i * S // 10, "sonar_0", 1.5, 0.05, 4.0, 0.0))
    args = ["build-grid", str(log), "--sensor", "sonar", "-o", str(tmp_path / "g.npz")]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 1 and "internal error" not in r.stderr
    assert "10 of them with no usable field_of_view: give sonar.model.beam_width_deg" in r.stderr
    cfg = tmp_path / "c.yaml"
    cfg.write_text("sonar:\n  model: {beam_width_deg: 5.0}\n")
    r = CliRunner().invoke(cli, [*args, "-c", str(cfg)])
    assert r.exit_code == 0, r.output
    assert load_grid(tmp_path / "g.npz").meta["health"]["sonar"]["used"] == 10


def test_a_laser_mounted_upside_down_is_mapped_as_it_sees(tmp_path: Path) -> None:
    """A laser hung under the robot (roll 180 degrees in TF) sees at beam angle a what an
    upright one sees at -a: both logs give one grid (it was mirrored), and info says so."""
    ranges = np.linspace(1.5, 3.0, 8).astype(np.float32)  # not symmetric: a mirror shows
    grids = []
    for roll in (0.0, math.pi):
        q = (math.sin(roll / 2), 0.0, 0.0, math.cos(roll / 2))  # about x
        log = tmp_path / f"roll{len(grids)}.mcap"
        with LogWriter(log) as w:
            w.write_transforms(
                "/tf_static", [Transform(0, "base_link", "laser", (0.1, 0.0, 0.3), q, True)], 0
            )
            write_poses(w, 10)
            for i in range(10):  # beam angles -0.35 .. 0.35: symmetric about 0
                r = ranges if roll == 0.0 else ranges[::-1].copy()
                w.write_scan("/scan", scan(i, r, angle_min=-0.35))
        out = tmp_path / f"roll{len(grids)}.npz"
        result = CliRunner().invoke(
            cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)]
        )
        assert result.exit_code == 0, result.output
        grids.append(load_grid(out).occupancy)
    np.testing.assert_array_equal(grids[1], grids[0])
    info = CliRunner().invoke(cli, ["info", str(tmp_path / "roll1.mcap")])
    assert "upside down (its scans are mapped mirrored)" in info.stdout
    assert (
        "upside down" not in CliRunner().invoke(cli, ["info", str(tmp_path / "roll0.mcap")]).stdout
    )


def test_odometry_of_another_frame_is_moved_to_the_base_frame(tmp_path: Path) -> None:
    """nav_msgs/Odometry gives its child_frame_id's pose (a tracking camera's, say): the base's
    pose is that composed with the base's pose in the camera frame (static TF)."""
    cam = (0.3, 0.1, 0.5)  # base_link -> camera_pose_frame: x, y, yaw
    grids = []
    for child in ("base_link", "camera_pose_frame", "nowhere"):
        log = tmp_path / f"{child}.mcap"
        with LogWriter(log) as w:
            write_mounts(w)
            w.write_transforms(
                "/tf_static",
                [
                    Transform(
                        0,
                        "base_link",
                        "camera_pose_frame",
                        (cam[0], cam[1], 0.2),
                        yaw_quaternion(cam[2]),
                        True,
                    )
                ],
                0,
            )
            for i in range(20):
                bx, yaw = 0.1 * i, 0.2
                if child == "base_link":
                    x, y, a = bx, 0.0, yaw
                else:  # the camera frame's pose: base ∘ cam
                    c, sn = math.cos(yaw), math.sin(yaw)
                    x, y, a = bx + c * cam[0] - sn * cam[1], sn * cam[0] + c * cam[1], yaw + cam[2]
                pose = PoseStamped(i * S // 10, "odom", (x, y, 0.0), yaw_quaternion(a), child)
                w.write_odometry("/odom", pose)
                w.write_scan("/scan", scan(i))
        out = tmp_path / f"{child}.npz"
        r = CliRunner().invoke(cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)])
        assert r.exit_code == 0, r.output
        grids.append((load_grid(out).occupancy, r.stderr))
    (base, _), (moved, _), (unlinked, err) = grids
    assert np.mean(np.abs(moved - base) > 0.01) < 0.002  # the same map, to rounding
    assert unlinked.shape != base.shape  # (taken as the base's: the test tells them apart)
    assert "are of frame nowhere, and no static TF links it to base_link" in err


def test_a_foxglove_scan_is_placed_by_its_pose_in_its_frame(tmp_path: Path) -> None:
    """foxglove.LaserScan carries the scan's origin in its frame (``pose``): scans in base_link
    with pose (0.5, 0, 90 deg) map as a ROS laser mounted there by TF."""
    from tests.support.logs import POSE_T, SCAN_T, TF_T, Item, write_foxglove_json

    at = (0.5, 0.0, math.pi / 2)
    mount = Transform(0, "base_link", "laser", (at[0], at[1], 0.3), yaw_quaternion(at[2]), True)
    ros, fox = tmp_path / "ros.mcap", tmp_path / "fox.mcap"
    with LogWriter(ros) as w:
        w.write_transforms("/tf_static", [mount], 0)
        write_poses(w, 10)
        for i in range(10):
            w.write_scan("/scan", scan(i))
    items = [Item("/tf_static", TF_T, [mount], 0)]
    for i in range(10):
        t = i * S // 10
        pose = PoseStamped(t, "map", (0.1 * i, 0.0, 0.0), yaw_quaternion(0.0))
        items.append(Item("/pose", POSE_T, pose, t))
        sc = dataclasses.replace(
            scan(i), frame_id="base_link", origin=at, intensities=np.zeros(8, np.float32)
        )
        items.append(Item("/scan", SCAN_T, sc, t))
    write_foxglove_json(fox, items)
    grids = []
    for log in (ros, fox):
        out = log.with_suffix(".npz")
        r = CliRunner().invoke(cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)])
        assert r.exit_code == 0, r.output
        grids.append(load_grid(out).occupancy)
    assert grids[0].shape == grids[1].shape
    assert np.mean(np.abs(grids[0] - grids[1]) > 0.01) < 0.002


def test_a_frame_below_an_upside_down_one_turns_the_other_way(tmp_path: Path) -> None:
    """base_link -> bracket (roll 180, at (0.2, 0.1)) -> laser ((0.05, 0.03), yaw 10 deg) is
    one transform base_link -> laser at (0.25, 0.07), heading -10 deg, upside down."""
    h = math.radians(5.0)
    flip = (1.0, 0.0, 0.0, 0.0)  # roll 180
    chains = {
        "two": [
            Transform(0, "base_link", "bracket", (0.2, 0.1, 0.4), flip, True),
            Transform(
                0, "bracket", "laser", (0.05, 0.03, 0.0), (0.0, 0.0, math.sin(h), math.cos(h)), True
            ),
        ],
        "one": [
            Transform(
                0,
                "base_link",
                "laser",
                (0.25, 0.07, 0.4),
                (math.cos(h), -math.sin(h), 0.0, 0.0),
                True,
            )
        ],
    }
    grids = []
    ranges = np.linspace(1.5, 3.0, 8).astype(np.float32)
    for name, chain in chains.items():
        log = tmp_path / f"{name}.mcap"
        with LogWriter(log) as w:
            w.write_transforms("/tf_static", chain, 0)
            write_poses(w, 10)
            for i in range(10):
                w.write_scan("/scan", scan(i, ranges))
        out = tmp_path / f"{name}.npz"
        r = CliRunner().invoke(cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)])
        assert r.exit_code == 0, r.output
        grids.append(load_grid(out).occupancy)
    assert grids[0].shape == grids[1].shape
    assert np.mean(np.abs(grids[0] - grids[1]) > 0.01) < 0.002


def test_a_corrupt_static_transform_is_a_data_error_unless_the_config_mounts_it(
    tmp_path: Path,
) -> None:
    log = tmp_path / "tf.mcap"
    with LogWriter(log) as w:
        write_mounts(w, laser=(math.nan, 0.0, 0.3))
        write_poses(w, 5)
        for i in range(5):
            w.write_scan("/scan", scan(i))
    args = ["build-grid", str(log), "--sensor", "laser", "-o", str(tmp_path / "g.npz")]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 1 and "internal error" not in result.stderr
    assert (
        "static transform base_link -> laser has NaN or infinite values or a zero quaternion"
        " (give laser.mount" in result.stderr
    )
    assert not (tmp_path / "g.npz").exists()
    config = tmp_path / "mount.yaml"
    config.write_text("laser:\n  mount: {x: 0.1, y: 0.0, yaw: 0.0}\n")
    result = CliRunner().invoke(cli, [*args, "-c", str(config)])
    assert result.exit_code == 0, result.output


@pytest.mark.slow
def test_camera_in_one_grid_with_sonar_keeps_the_low_boxes(tmp_path: Path) -> None:
    out = tmp_path / "cs.npz"
    args = [
        "build-grid",
        str(SAMPLES / "low_obstacles.mcap"),
        "--sensor",
        "camera",
        "--sensor",
        "sonar",
        "--camera",
        str(SAMPLES / "low_obstacles.truth.yaml"),
        "-o",
        str(out),
    ]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    grid = align_to(load_grid(out), load_grid(SAMPLES / "low_obstacles.pattern.npz").spec)
    assert set(grid.meta["health"]) == {"camera", "sonar"}
    for x0, y0, x1, y1 in BOXES:  # 10 x 8 and 8 x 8 cells; their borders at least
        assert (region(grid, x0 - 0.05, y0 - 0.05, x1 + 0.05, y1 + 0.05) > 0.65).sum() >= 25
    missing = CliRunner().invoke(cli, [*args[:6], "-o", str(tmp_path / "x.npz")])
    assert missing.exit_code == 2 and "needs --camera" in missing.stderr


def write_blind_laser_log(path: Path) -> None:
    """Twenty blind laser scans (every one of 16 beams inf), with sonar echoes at 1.5 m."""
    with LogWriter(path) as w:
        write_mounts(w)
        write_poses(w, 20)
        for i in range(20):
            w.write_scan("/scan", scan(i, np.full(16, np.inf, np.float32), step=0.05))
            w.write_range(
                "/sonar", RangeReading(i * S // 10, "sonar_0", 1.5, 0.15, 10.0, math.radians(27.0))
            )


def test_a_grid_no_sensor_put_anything_into_is_an_error(tmp_path: Path) -> None:
    log = tmp_path / "blind.mcap"
    write_blind_laser_log(log)
    out = tmp_path / "g.npz"
    result = CliRunner().invoke(cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)])
    assert result.exit_code == 1, result.stderr
    (line,) = result.stderr.splitlines()
    assert line.startswith(f"error: {log}: no laser (/scan) reading was used (20 messages: 20 ")
    assert "scans blind" in line and "the grid would hold nothing" in line
    assert not out.exists()
    # beside a sensor that saw something: a warning, and the grid of the other's readings
    result = CliRunner().invoke(
        cli, ["build-grid", str(log), "--sensor", "laser", "--sensor", "sonar", "-o", str(out)]
    )
    assert result.exit_code == 0, result.stderr
    warnings = [ln for ln in result.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1 and "no laser (/scan) reading was used" in warnings[0]
    assert (
        "laser: 20 messages, 0 readings used" in result.stderr and "20 blind scans" in result.stderr
    )
    assert (load_grid(out).occupancy > 0.5).any()  # the sonar's arc


def test_poses_far_from_the_origin_are_an_error_naming_the_log(tmp_path: Path) -> None:
    log = tmp_path / "far.mcap"
    with LogWriter(log) as w:
        write_mounts(w)
        for i in range(5):
            w.write_pose(
                "/pose", PoseStamped(i * S // 10, "map", (1e15, 0.0, 0.0), yaw_quaternion(0))
            )
            w.write_scan("/scan", scan(i))
    result = CliRunner().invoke(
        cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(tmp_path / "g.npz")]
    )
    assert result.exit_code != 0 and "Traceback" not in result.stderr
    (line,) = result.stderr.splitlines()
    assert (
        line.startswith(f"error: {log}: the grid reaches 1e+15 m") and "poses span x 1e+15" in line
    )


def test_the_camera_inputs_name_their_files_not_the_gaussian_keyword(tmp_path: Path) -> None:
    from occfuse.stages.build_grid import CameraInputs

    assert CameraInputs("cam.yaml").files() == ["cam.yaml"]  # (no file called "gaussian")
    assert CameraInputs(tmp_path / "c.yaml", "p.npz").files() == [tmp_path / "c.yaml", "p.npz"]
    assert CameraInputs(object(), "p.npz").files() == ["p.npz"]  # a camera given as an object


def test_info_counts_a_ring_once_though_its_readings_are_logged_apart(tmp_path: Path) -> None:
    """A recorder logs the 8 readings of one sonar ring 1 ms apart; their header stamp is one:
    the ring rate is 5 Hz, not the 40-odd Hz of distinct log times."""
    log = tmp_path / "rings.mcap"
    with LogWriter(log) as w:
        write_mounts(w)
        for i in range(10):
            t = S + i * S // 5  # (a zero header stamp would read as "none")
            for k in range(8):
                reading = RangeReading(t, "sonar_0", 1.5, 0.15, 10.0, math.radians(27.0))
                w.write_range("/sonar", reading, log_time_ns=t + k * 1_000_000)
    info = json.loads(CliRunner().invoke(cli, ["info", str(log), "--json"]).stdout)
    sonar = next(t for t in info["topics"] if t["topic"] == "/sonar")
    assert sonar["count"] == 80 and sonar["rate_hz"] == pytest.approx(5.0)


def test_auto_poses_fall_back_to_the_pose_topic_when_the_tf_chain_is_never_whole(
    tmp_path: Path,
) -> None:
    """map -> odom recorded only before odom -> base_link starts: no time holds the whole
    chain, so auto takes the pose topic (it did before TF came first) instead of failing."""
    log = tmp_path / "apart.mcap"
    with LogWriter(log) as w:
        write_mounts(w)
        write_poses(w, 20)
        for i in range(3):
            t = i * S // 10
            tr = Transform(t, "map", "odom", (0.1 * i, 0.0, 0.0), yaw_quaternion(0.1 * i))
            w.write_transforms("/tf", [tr], t)
        for i in range(10, 13):
            t = i * S // 10
            tr = Transform(t, "odom", "base_link", (0.1 * i, 0.0, 0.0), yaw_quaternion(0.0))
            w.write_transforms("/tf", [tr], t)
        for i in range(20):
            w.write_scan("/scan", scan(i))
    out = tmp_path / "g.npz"
    r = CliRunner().invoke(cli, ["build-grid", str(log), "--sensor", "laser", "-o", str(out)])
    assert r.exit_code == 0, r.output
    g = load_grid(out)
    assert g.meta["poses"]["source"] == "topic" and g.meta["health"]["laser"]["used"] == 160


def test_two_laser_topics_from_one_frame_are_warned_of(tmp_path: Path) -> None:
    """/base_scan beside /base_scan_filtered (no /scan): both are mapped, as a front and a
    rear laser would be, but one frame says it is one laser twice."""
    log = tmp_path / "twice.mcap"
    with LogWriter(log) as w:
        write_mounts(w)
        write_poses(w, 10)
        for i in range(10):
            w.write_scan("/base_scan", scan(i))
            w.write_scan("/base_scan_filtered", scan(i))
    _two_lasers(tmp_path / "fr.mcap", ("/scan_front", "/scan_rear"))  # two frames: no word
    said = {}
    for name in ("twice", "fr"):
        out = tmp_path / f"{name}.npz"
        log_in = str(tmp_path / f"{name}.mcap")
        r = CliRunner().invoke(cli, ["build-grid", log_in, "--sensor", "laser", "-o", str(out)])
        assert r.exit_code == 0, r.output
        said[name] = r.stderr
    assert (
        "laser topics /base_scan, /base_scan_filtered come from one frame (laser)"
        in (said["twice"])
    )
    assert "come from one frame" not in said["fr"]
