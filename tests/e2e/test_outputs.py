"""Grid outputs: the MCAP grid's stamp, the PNG as map_server loads it, --png with --map-yaml,
and info's rates."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.core.grid import Grid, GridSpec
from occfuse.io.grid_mcap import save_grid_mcap
from occfuse.io.grids import load_grid, save_grid
from occfuse.io.log_writer import LogWriter
from occfuse.stages.import_carmen import import_carmen_to_files
from occfuse.types import PoseStamped, RangeReading

LAST_S = 100.0 + 0.1 * 19  # the last scan of small_log


def small_log(folder: Path) -> Path:
    """A 20-scan laser log (via CARMEN import): scans every 0.1 s from t = 100 s."""
    rng = np.random.default_rng(0)
    lines = []
    for k in range(20):
        t = 100.0 + 0.1 * k
        r = " ".join(f"{v:.2f}" for v in rng.uniform(1.0, 4.0, 90))
        lines.append(f"FLASER 90 {r} {0.02 * k} 0 0 {0.02 * k} 0.1 0.01 {t} host {t}")
    (folder / "s.log").write_text("\n".join(lines) + "\n")
    import_carmen_to_files(folder / "s.log", folder / "s.mcap")
    return folder / "s.mcap"


def invoke(*args: str | Path) -> tuple[int, str, str]:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    return result.exit_code, result.stdout, result.stderr


def mcap_grid(path: Path) -> tuple[int, int, int]:
    """(log time, publish time, header stamp) of the one OccupancyGrid in ``path``."""
    from mcap_ros2.reader import read_ros2_messages

    (m,) = list(read_ros2_messages(str(path)))
    stamp = m.ros_msg.header.stamp
    return m.log_time_ns, m.publish_time_ns, stamp.sec * 1_000_000_000 + stamp.nanosec


# --- 1. the MCAP grid's time ---------------------------------------------------------------


def test_mcap_out_is_stamped_at_the_last_reading(tmp_path: Path) -> None:
    log = small_log(tmp_path)
    code, _, err = invoke(
        "build-grid", log, "--sensor", "laser", "-o", tmp_path / "a.npz", "--mcap-out",
        tmp_path / "a.mcap",
    )  # fmt: skip
    assert code == 0, err
    last = round(LAST_S * 1e9)
    assert load_grid(tmp_path / "a.npz").meta["stamp_ns"] == last
    assert mcap_grid(tmp_path / "a.mcap") == (last, last, last)
    # fused grid files: the latest of the sources' stamps
    g = load_grid(tmp_path / "a.npz")
    older = Grid(g.occupancy, g.spec, g.frame_id, {**g.meta, "stamp_ns": last - 10**9})
    save_grid(older, tmp_path / "b.npz")
    code, _, err = invoke(
        "fuse", tmp_path / "b.npz", tmp_path / "a.npz", "--method", "two-grid", "-o",
        tmp_path / "f.npz", "--mcap-out", tmp_path / "f.mcap",
    )  # fmt: skip
    assert code == 0, err
    assert mcap_grid(tmp_path / "f.mcap") == (last, last, last)


def test_a_grid_without_a_stamp_is_written_at_time_zero(tmp_path: Path) -> None:
    grid = Grid(np.full((3, 4), 0.5, np.float32), GridSpec((0.0, 0.0), 0.1, (3, 4)))
    save_grid_mcap(grid, tmp_path / "a.mcap")
    assert mcap_grid(tmp_path / "a.mcap") == (0, 0, 0)
    for bad in ("soon", -5, True, 2**80):
        odd = Grid(grid.occupancy, grid.spec, meta={"stamp_ns": bad})
        save_grid_mcap(odd, tmp_path / "b.mcap", overwrite=True)
        assert mcap_grid(tmp_path / "b.mcap") == (0, 0, 0)


def test_plan_mcap_out_holds_the_map_and_the_path(tmp_path: Path) -> None:
    """``plan --mcap-out``: /map as the grid planned on, /plan the path.json waypoints, each pose
    facing the next, both in the grid's frame at its stamp; an empty Path when there is none."""
    from mcap_ros2.reader import read_ros2_messages

    from occfuse.io.grids import grid_to_occupancy_msg_values

    occ = np.zeros((40, 60), np.float32)
    occ[0], occ[-1], occ[:, 0], occ[:, -1] = 1.0, 1.0, 1.0, 1.0
    occ[20, :45] = 1.0  # a wall to go round
    occ[5:10, 30:35] = 0.5  # unknown
    stamp = 1_700_000_000_123_456_789
    grid = Grid(occ, GridSpec((-1.0, 2.0), 0.1, occ.shape), "odom", {"stamp_ns": stamp})
    save_grid(grid, tmp_path / "g.npz")
    code, _, err = invoke(
        "plan", tmp_path / "g.npz", "--start", "0.5,2.8", "--goal", "0.5,5.4", "-o",
        tmp_path / "p.json", "--mcap-out", tmp_path / "p.mcap",
    )  # fmt: skip
    assert code == 0, err
    by_topic = {m.channel.topic: m for m in read_ros2_messages(str(tmp_path / "p.mcap"))}
    assert set(by_topic) == {"/map", "/plan"}
    grid_msg, path_msg = by_topic["/map"].ros_msg, by_topic["/plan"].ros_msg
    expected = grid_to_occupancy_msg_values(load_grid(tmp_path / "g.npz")).ravel()
    assert np.array_equal(np.asarray(grid_msg.data, np.int8), expected)
    assert (grid_msg.info.width, grid_msg.info.height) == (60, 40)
    for m in (grid_msg, path_msg):
        assert m.header.frame_id == "odom"
        assert m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec == stamp
    assert by_topic["/plan"].log_time_ns == stamp
    waypoints = np.array(json.loads((tmp_path / "p.json").read_text())["waypoints"]["world_m"])
    assert len(waypoints) > 10
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in path_msg.poses])
    np.testing.assert_allclose(xy, waypoints, atol=1e-9)
    yaw = np.array(
        [2 * np.arctan2(p.pose.orientation.z, p.pose.orientation.w) for p in path_msg.poses]
    )
    step = np.diff(xy, axis=0)
    heading = np.arctan2(step[:, 1], step[:, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw[:-1] - heading))), 0.0, atol=1e-9)
    assert yaw[-1] == pytest.approx(yaw[-2])
    assert all(p.header.frame_id == "odom" for p in path_msg.poses)
    # no path: exit 3, the files written, the Path empty
    occ[20, :] = 1.0
    save_grid(Grid(occ, grid.spec, "odom"), tmp_path / "closed.npz")
    code, _, err = invoke(
        "plan", tmp_path / "closed.npz", "--start", "0.5,2.8", "--goal", "0.5,5.4", "-o",
        tmp_path / "q.json", "--mcap-out", tmp_path / "q.mcap",
    )  # fmt: skip
    assert code == 3, err
    (m,) = [m for m in read_ros2_messages(str(tmp_path / "q.mcap")) if m.channel.topic == "/plan"]
    assert list(m.ros_msg.poses) == []
    # the MCAP cannot go to standard output
    code, _, err = invoke(
        "plan", tmp_path / "g.npz", "--start", "0.5,2.8", "--goal", "0.5,5.4", "-o",
        tmp_path / "r.json", "--mcap-out", "-",
    )  # fmt: skip
    assert code == 2 and "--mcap-out" in err, err
    assert not (tmp_path / "r.json").exists()


# --- 2. the PNG as map_server loads it -------------------------------------------------------


def nav2_scale(doc: dict, bgra: np.ndarray) -> np.ndarray:
    """nav2 map_io ``loadMapFromFile`` in scale mode: a pixel not opaque is -1; else
    ``occ = 1 - mean(r, g, b) / 255``, 100 above occupied_thresh, 0 below free_thresh,
    ``rint((occ - free) / (occ_t - free) * 100)`` between. Returned with row 0 at the bottom
    (map_server flips the image rows)."""
    shade = bgra[..., :3].astype(np.float64).mean(axis=2) / 255.0
    occ = 1.0 - shade if not doc["negate"] else shade
    occ_t, free_t = doc["occupied_thresh"], doc["free_thresh"]
    ramp = np.rint((occ - free_t) / (occ_t - free_t) * 100.0)
    cell = np.where(occ_t < occ, 100, np.where(occ < free_t, 0, ramp))
    cell = np.where(bgra[..., 3] != 255, -1, cell)
    return np.flipud(cell).astype(np.int8)


def ros1_scale(doc: dict, bgra: np.ndarray) -> np.ndarray:
    """ROS 1 map_server ``image_loader`` in scale mode: ``occ = (255 - mean(r, g, b)) / 255``;
    100 above occupied_thresh, 0 below free_thresh, else -1 when the raw alpha byte is below
    1.0 (only alpha 0), else ``1 + 98 * ratio``."""
    avg = bgra[..., :3].astype(np.float64).sum(axis=2) / 3.0
    occ = (255.0 - avg) / 255.0
    occ_t, free_t = doc["occupied_thresh"], doc["free_thresh"]
    ratio = (occ - free_t) / (occ_t - free_t)
    between = np.where(bgra[..., 3] < 1.0, -1, 1 + 98 * ratio)
    cell = np.where(occ > occ_t, 100, np.where(occ < free_t, 0, between))
    return np.flipud(cell).astype(np.int8)


def test_the_png_loads_in_map_server_with_unknown_as_minus_one(tmp_path: Path) -> None:
    occ = np.array([[0.0, 1.0, 0.5, 0.25], [0.5, 0.75, 0.0, 1.0]], np.float32)
    grid = Grid(occ, GridSpec((1.0, -2.0), 0.05, occ.shape), meta={"k": 1})
    save_grid(grid, tmp_path / "g.png")
    doc = yaml.safe_load((tmp_path / "g.yaml").read_text())
    assert doc["mode"] == "scale" and doc["image"] == "g.png"
    image = cv2.imread(str(tmp_path / "g.png"), cv2.IMREAD_UNCHANGED)
    assert image.shape == (2, 4, 4)
    unknown, free, occupied = occ == 0.5, occ == 0.0, occ == 1.0
    nav2 = nav2_scale(doc, image)
    assert (nav2[unknown] == -1).all() and (nav2[free] == 0).all()
    assert (nav2[occupied] == 100).all()
    assert nav2[0, 3] == 25 and nav2[1, 1] == 75  # probabilities kept in between
    ros1 = ros1_scale(doc, image)
    assert (ros1[unknown] == -1).all() and (ros1[~unknown] >= 0).all()
    assert (ros1[free] == 1).all() and (ros1[occupied] == 99).all()  # ROS 1's 1 .. 99 ramp
    # a person sees the grey levels: colour channels are rint(255 (1 - P)) everywhere
    gray = np.rint(255.0 * (1.0 - occ.astype(np.float64)))
    np.testing.assert_array_equal(image[..., 0], np.flipud(gray))
    # and occfuse loads its own PNG back as before, unknown as unknown
    back = load_grid(tmp_path / "g.png")
    expected = ((255 - gray) / 255).astype(np.float32)
    np.testing.assert_array_equal(back.occupancy[~unknown], expected[~unknown])
    assert (back.occupancy[unknown] == 0.5).all() and back.meta == {"k": 1}


# --- 3. --png and --map-yaml of one stem -------------------------------------------------------


def test_png_and_map_yaml_of_one_stem_work_together(tmp_path: Path) -> None:
    occ = np.array([[0.0, 1.0, 0.5], [0.1, 0.9, 0.3]], np.float32)
    save_grid(Grid(occ, GridSpec((0.0, 0.0), 0.1, occ.shape)), tmp_path / "a.npz")
    save_grid(Grid(occ, GridSpec((0.0, 0.0), 0.1, occ.shape)), tmp_path / "b.npz")
    png, map_yaml = tmp_path / "m.png", tmp_path / "m.yaml"
    args = ["fuse", tmp_path / "a.npz", tmp_path / "b.npz", "--method", "two-grid"]
    code, _, err = invoke(*args, "-o", tmp_path / "f.npz", "--png", png, "--map-yaml", map_yaml)
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.glob("m.*")) == ["m.pgm", "m.png", "m.yaml"]
    doc = yaml.safe_load(map_yaml.read_text())
    assert (doc["image"], doc["mode"]) == ("m.pgm", "trinary")  # the map.yaml is the sidecar
    assert cv2.imread(str(png), cv2.IMREAD_UNCHANGED).shape == (2, 3, 4)
    # the PNG then loads through the map.yaml only
    with pytest.raises(Exception, match=r"describes image m\.pgm"):
        load_grid(png)
    # -o P.png with --map-yaml P.yaml too
    code, _, err = invoke(*args, "-o", tmp_path / "n.png", "--map-yaml", tmp_path / "n.yaml")
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.glob("n.*")) == ["n.pgm", "n.png", "n.yaml"]
    # two outputs of one name are still refused
    code, _, err = invoke(*args, "-o", tmp_path / "x.yaml", "--map-yaml", tmp_path / "x.yaml")
    assert code == 2 and "output named twice" in err


# --- 4. info's rates --------------------------------------------------------------------------


def test_info_rates_count_distinct_stamps(tmp_path: Path) -> None:
    log = tmp_path / "r.mcap"
    t0 = 1_700_000_000_000_000_000
    with LogWriter(log) as w:
        for k in range(5):  # a ring of 4 sonar readings at each of 5 stamps, 10 Hz
            for i in range(4):
                w.write_range("/sonar", RangeReading(t0 + k * 10**8, f"sonar_{i}", 0.4, 0.1, 5, 1))
        for _ in range(30):  # 30 poses all at one stamp
            w.write_pose("/pose", PoseStamped(t0, "map", (0, 0, 0), (0, 0, 0, 1)))
    code, out, err = invoke("info", log, "--json")
    assert code == 0, err
    topics = {t["topic"]: t for t in json.loads(out)["topics"]}
    assert topics["/sonar"]["rate_hz"] == pytest.approx(10.0)
    assert topics["/pose"]["rate_hz"] is None and topics["/pose"]["count"] == 30
    code, out, _ = invoke("info", log)
    row = next(line for line in out.splitlines() if "/pose" in line)
    assert " - " in row.replace("│", " ") and "365" not in row


def test_no_command_writes_over_its_own_input(tmp_path: Path) -> None:
    log = tmp_path / "in.mcap"
    log.write_bytes(
        (Path(__file__).resolve().parents[2] / "sample_logs" / "normal.mcap").read_bytes()
    )
    grid = tmp_path / "g.npz"
    save_grid(Grid(np.zeros((20, 20), np.float32), GridSpec((0.0, 0.0), 0.1, (20, 20))), grid)
    before = {p: p.read_bytes() for p in (log, grid)}
    runs = [
        [
            "build-grid",
            str(log),
            "--sensor",
            "laser",
            "-o",
            str(tmp_path / "x.npz"),
            "--mcap-out",
            str(log),
        ],
        ["fuse", str(grid), str(grid), "-o", str(grid)],
        [
            "plan",
            str(grid),
            "--start",
            "0.5,0.5",
            "--goal",
            "1.5,1.5",
            "-o",
            str(tmp_path / "p.json"),
            "--png",
            str(grid),
        ],
    ]
    for args in runs:
        result = CliRunner().invoke(cli, [*args, "--overwrite"])
        assert result.exit_code == 2, result.stderr
        assert "output is also an input" in result.stderr
    assert {p: p.read_bytes() for p in before} == before
    assert not (tmp_path / "x.npz").exists() and not (tmp_path / "p.json").exists()
