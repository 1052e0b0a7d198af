"""CARMEN import: every line type, malformed input, and the real Intel Research Lab log."""

from __future__ import annotations

import bz2
import gzip
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import ndimage

from occfuse.cli.main import cli
from occfuse.errors import LogFormatError
from occfuse.io.log_writer import LogWriter
from occfuse.io.logs import LogReader
from occfuse.stages.build_config import BuildConfig, GridSection
from occfuse.stages.build_grid import build_grid
from occfuse.stages.import_carmen import import_carmen_to_files as import_carmen
from occfuse.types import PoseStamped

REAL = Path(__file__).resolve().parents[2] / "sample_logs" / "real" / "intel-corrected.mcap"


def flaser(n: int, r: float, x: float, y: float, th: float, t: float) -> str:
    ranges = " ".join([f"{r:.2f}"] * n)
    return f"FLASER {n} {ranges} {x} {y} {th} {x} {y} {th} {t} host {t}"


LOG = "\n".join(
    [
        "# CARMEN Logfile",
        "PARAM robot_frontlaser_offset 0.25 nohost 0",
        "ODOM 1.0 2.0 0.5 0.1 0.0 0.0 10.0 host 10.0",
        flaser(180, 2.0, 1.0, 2.0, 0.5, 10.1),
        "ODOM 1.0 oops 0.5 0.1 0.0 0.0 10.2 host 10.2",  # malformed: not a number
        "FLASER 3 1 2 3 4",  # malformed: too few fields
        "TRUEPOS 1.1 2.1 0.6 1.0 2.0 0.5 10.3 host 10.3",
        "NEFF 15",
        "ROBOTLASER1 0 -1.5708 3.1416 0.0175 50.0 0.01 0 5 1.0 1.5 81.0 2.0 2.5 0 "
        "1.2 2.0 0.0 1.0 2.0 0.0 0.1 0.0 1.0 1.0 0.0 10.4 host 10.4",
        "RLASER 4 1.0 1.0 1.0 99.0 0 0 3.14 0 0 3.14 10.5 host 10.5",
        "",
    ]
)


def test_each_line_type_becomes_its_topic(tmp_path: Path) -> None:
    src = tmp_path / "a.log"
    src.write_text(LOG)
    report = import_carmen(src, tmp_path / "a.mcap")
    assert report.messages == {
        "PARAM": 1,
        "ODOM": 1,
        "FLASER": 1,
        "TRUEPOS": 1,
        "ROBOTLASER1": 1,
        "RLASER": 1,
    }
    assert report.malformed == 2
    assert [n for n, _ in report.malformed_lines] == [5, 6]
    reader = LogReader(tmp_path / "a.mcap")
    msgs = list(reader.read())
    by_topic: dict[str, list] = {}
    for topic, m in msgs:
        by_topic.setdefault(topic, []).append(m)
    scan = by_topic["/scan"][0]
    assert scan.ranges.shape == (180,) and scan.angle_min == pytest.approx(-math.pi / 2)
    assert scan.angle_increment == pytest.approx(math.pi / 180)
    assert scan.stamp_ns == 10_100_000_000
    pose = by_topic["/pose"][0].to_2d()  # the laser pose less the 0.25 m offset
    assert pose.x == pytest.approx(1.0 - 0.25 * math.cos(0.5))
    assert pose.y == pytest.approx(2.0 - 0.25 * math.sin(0.5))
    assert pose.yaw == pytest.approx(0.5)
    tf = {t.child: t for trs in by_topic["/tf_static"] for t in trs}
    assert tf["laser"].translation == pytest.approx((0.25, 0.0, 0.0))
    assert by_topic["/odom"][0].to_2d().x == pytest.approx(1.0)
    assert by_topic["/truepos"][0].to_2d().yaw == pytest.approx(0.6)
    # ROBOTLASER1: start angle, resolution and max range from the line; 81 m >= 50 m -> inf
    rl = by_topic["/scan"][1]
    assert rl.angle_min == pytest.approx(-1.5708) and rl.angle_increment == pytest.approx(0.0175)
    assert np.isinf(rl.ranges[2]) and rl.ranges[0] == pytest.approx(1.0)
    assert by_topic["/pose"][1].to_2d().x == pytest.approx(1.0)
    rear = by_topic["/scan_rear"][0]
    assert rear.frame_id == "laser_rear" and np.isinf(rear.ranges[3])


@pytest.mark.parametrize(
    "param",
    [
        "PARAM robot_front_laser_max -5",
        "PARAM robot_front_laser_max 0",
        "PARAM laser_front_laser_fov 0",
        "PARAM laser_front_laser_fov 400",
    ],
)
def test_impossible_laser_params_are_malformed_lines_not_used(tmp_path: Path, param: str) -> None:
    # a negative maximum range made every reading a no-return (inf), a zero fov every beam one
    src = tmp_path / "p.log"
    src.write_text(param + "\n" + flaser(180, 2.0, 1.0, 2.0, 0.5, 10.1) + "\n")
    report = import_carmen(src, tmp_path / "p.mcap")
    assert report.malformed == 1 and report.malformed_lines[0][0] == 1
    ((_, scan),) = LogReader(tmp_path / "p.mcap").read(["/scan"])
    assert scan.range_max == 80.0 and np.isfinite(scan.ranges).all()  # the defaults
    assert scan.angle_increment == pytest.approx(math.pi / 180)


@pytest.mark.parametrize("opener", [gzip.open, bz2.open])
def test_compressed_input_is_streamed(tmp_path: Path, opener) -> None:
    src = tmp_path / "a.log.z"
    with opener(src, "wt") as f:
        f.write(LOG)
    report = import_carmen(src, tmp_path / "a.mcap")
    assert report.written["/scan"] == 2


def test_not_a_carmen_log(tmp_path: Path) -> None:
    src = tmp_path / "notes.txt"
    src.write_text("\n".join(f"hello world {i}" for i in range(100)))
    with pytest.raises(LogFormatError, match="not a CARMEN log"):
        import_carmen(src, tmp_path / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()
    empty = tmp_path / "empty.log"
    empty.write_text("# only a comment\nFLASER 3 1 2\n")
    with pytest.raises(LogFormatError, match="no FLASER"):
        import_carmen(empty, tmp_path / "y.mcap")
    broken = tmp_path / "broken.gz"
    broken.write_bytes(b"\x1f\x8b\x08\x00garbage")
    with pytest.raises(LogFormatError):
        import_carmen(broken, tmp_path / "z.mcap")
    assert not any(p.suffix == ".mcap" for p in tmp_path.iterdir())


def test_import_cli_reports_malformed_lines(tmp_path: Path) -> None:
    src = tmp_path / "a.log"
    src.write_text(LOG)
    result = CliRunner().invoke(cli, ["import", "carmen", str(src), "-o", str(tmp_path / "o.mcap")])
    assert result.exit_code == 0, result.output
    assert "2 malformed" in result.stderr and "line 5" in result.stderr
    again = CliRunner().invoke(cli, ["import", "carmen", str(src), "-o", str(tmp_path / "o.mcap")])
    assert again.exit_code == 2


def structure(log: Path) -> dict[str, float]:
    """Wall and room structure of a laser map at 10 cm."""
    cfg = BuildConfig(grid=GridSection(resolution=0.1, extent_range=2.0))
    g = build_grid(log, ["laser"], cfg).grid
    occ, free = g.occupancy > 0.65, g.occupancy < 0.35
    lab, _ = ndimage.label(ndimage.binary_dilation(occ, np.ones((3, 3))), np.ones((3, 3)))
    spans = sorted(
        (
            max(s[0].stop - s[0].start, s[1].stop - s[1].start) * 0.1
            for s in ndimage.find_objects(lab)
        ),
        reverse=True,
    )
    thickness = float(np.quantile(ndimage.distance_transform_edt(occ)[occ], 0.99))
    fl, nf = ndimage.label(free)
    main = fl == 1 + int(np.argmax(ndimage.sum(free, fl, range(1, nf + 1))))
    ring = ndimage.binary_dilation(main, np.ones((3, 3))) & ~main
    return {
        "longest": spans[0],
        "fifth": spans[4],
        "thickness": thickness,
        "enclosed": float((occ & ring).sum() / ring.sum()),
    }


def test_the_real_log_maps_to_long_thin_walls_enclosing_the_rooms() -> None:
    s = structure(REAL)
    assert s["longest"] >= 20.0  # the lab is about 30 m across; corridors are walled end to end
    assert s["fifth"] >= 10.0
    assert s["thickness"] <= 1.5  # walls one cell thick: single, no smearing
    assert s["enclosed"] >= 0.65  # the free space is bounded by walls, not by unknown


def test_the_structure_test_fails_on_a_smeared_map(tmp_path: Path) -> None:
    """The same scans with drifting poses (as raw odometry would give) fail the test."""
    drifted = tmp_path / "drifted.mcap"
    rng = np.random.default_rng(0)
    reader = LogReader(REAL)
    with LogWriter(drifted) as w:
        walk = np.zeros(3)
        for topic, m in reader.read(["/scan", "/pose", "/tf_static"]):
            if topic == "/scan":
                w.write_scan(topic, m)
            elif topic == "/tf_static":
                w.write_transforms(topic, m)
            else:
                walk += rng.normal(0, [0.03, 0.03, 0.01])
                p = m.to_2d()
                yaw = p.yaw + walk[2]
                w.write_pose(
                    topic,
                    PoseStamped(
                        m.stamp_ns,
                        "map",
                        (p.x + walk[0], p.y + walk[1], 0.0),
                        (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)),
                    ),
                )
    s = structure(drifted)
    assert s["thickness"] > 1.5 or s["enclosed"] < 0.65


@pytest.mark.parametrize(
    ("n", "step_deg", "last_deg"),
    [(180, 1.0, 89.0), (181, 1.0, 90.0), (360, 0.5, 89.5), (361, 0.5, 90.0), (91, 2.0, 90.0)],
)
def test_flaser_beams_are_spaced_as_carmen_reads_them(
    tmp_path: Path, n: int, step_deg: float, last_deg: float
) -> None:
    """CARMEN's reader puts 181 beams 1 degree apart (the last at +90), 361 half a degree
    apart; dividing 180 degrees by n (0.9945 degrees for 181) bent the walls of such logs."""
    src = tmp_path / "n.log"
    src.write_text(flaser(n, 2.0, 1.0, 2.0, 0.0, 10.0) + "\n")
    import_carmen(src, tmp_path / "n.mcap")
    scan = next(m for t, m in LogReader(tmp_path / "n.mcap").read() if t == "/scan")
    assert scan.angle_min == pytest.approx(-math.pi / 2)
    assert math.degrees(scan.angle_increment) == pytest.approx(step_deg)
    assert math.degrees(scan.angles[-1]) == pytest.approx(last_deg)


@pytest.mark.parametrize("suffix", [".gz", ".bz2"])
def test_a_compressed_log_cut_short_says_so_and_how_to_read_the_rest(
    tmp_path: Path, suffix: str
) -> None:
    import bz2
    import gzip

    text = "\n".join(flaser(180, 2.0, 0.1 * k, 0.0, 0.0, 10.0 + k) for k in range(300)) + "\n"
    packed = (gzip.compress if suffix == ".gz" else bz2.compress)(text.encode())
    src = tmp_path / f"cut.log{suffix}"
    src.write_bytes(packed[: len(packed) // 2])
    out = tmp_path / "cut.mcap"
    result = CliRunner().invoke(cli, ["import", "carmen", str(src), "-o", str(out)])
    assert result.exit_code == 1 and "internal error" not in result.stderr
    assert "the compressed file is cut short" in result.stderr and "part.log" in result.stderr
    assert not out.exists()
