"""CARMEN import: the lasers' no-return range (PARAM, detected, --max-range) and odometry poses."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.io.logs import LogReader
from occfuse.stages.import_carmen import import_carmen_to_files as import_carmen

NO_RETURN = 51.15


def carmen_log(
    n_scans: int = 60,
    share: float = 0.3,
    no_return: float | None = NO_RETURN,
    params: tuple[str, ...] = (),
    corrected: bool = True,
    truepos: bool = False,
    seed: int = 0,
    odom_fields_corrected: bool = False,
) -> tuple[str, int]:
    """A CARMEN text log: a robot driving along x, 180-beam FLASER scans with ranges spread over
    0.5 .. 20 m and ``share`` of them at ``no_return``; the number of no-return readings."""
    rng = np.random.default_rng(seed)
    lines = ["# CARMEN Logfile", *params]
    hits = 0
    for k in range(n_scans):
        t = 100.0 + 0.1 * k
        ranges = rng.uniform(0.5, 20.0, 180)
        if no_return is not None:
            at = rng.random(180) < share
            ranges[at] = no_return
            hits += int(at.sum())
        x, y, th = 0.05 * k, 0.0, 0.0
        ox, oy, oth = (x, y, th) if not corrected else (x + 0.05 * k, 0.01 * k, 0.01 * k)
        text = " ".join(f"{r:.2f}" for r in ranges)
        lines.append(f"ODOM {ox} {oy} {oth} 0.5 0.0 0.0 {t} host {t}")
        fx, fy, fth = (x, y, th) if odom_fields_corrected else (ox, oy, oth)
        lines.append(f"FLASER 180 {text} {x} {y} {th} {fx} {fy} {fth} {t} host {t}")
        if truepos:
            lines.append(f"TRUEPOS {x} {y} {th} {ox} {oy} {oth} {t} host {t}")
    return "\n".join(lines) + "\n", hits


def scans(log: Path) -> np.ndarray:
    return np.stack([m.ranges for _, m in LogReader(log).read(["/scan"])])


def test_a_no_return_value_is_detected_and_written_as_inf(tmp_path: Path) -> None:
    text, hits = carmen_log()
    (tmp_path / "a.log").write_text(text)
    report = import_carmen(tmp_path / "a.log", tmp_path / "a.mcap")
    nr = report.no_return["front"]
    assert (nr.source, nr.range_m) == ("detected", NO_RETURN)
    assert nr.share == pytest.approx(hits / (60 * 180))
    assert report.no_return_readings["front"] == hits
    assert "51.15 m (detected" in report.summary() and f"{hits} readings written as inf" in (
        report.summary()
    )
    r = scans(tmp_path / "a.mcap")
    assert int(np.isinf(r).sum()) == hits and float(r[np.isfinite(r)].max()) <= 20.0


def test_param_wins_over_the_detection(tmp_path: Path) -> None:
    text, hits = carmen_log(params=("PARAM laser_front_laser_max 15.0 nohost 0",))
    (tmp_path / "a.log").write_text(text)
    report = import_carmen(tmp_path / "a.log", tmp_path / "a.mcap")
    nr = report.no_return["front"]
    assert (nr.source, nr.range_m) == ("PARAM laser_front_laser_max", 15.0)
    r = scans(tmp_path / "a.mcap")
    assert report.no_return_readings["front"] == int(np.isinf(r).sum()) > hits
    assert float(r[np.isfinite(r)].max()) < 15.0


def test_max_range_wins_over_param_and_detection(tmp_path: Path) -> None:
    text, _ = carmen_log(params=("PARAM laser_front_laser_max 15.0 nohost 0",))
    (tmp_path / "a.log").write_text(text)
    report = import_carmen(tmp_path / "a.log", tmp_path / "a.mcap", max_range=60.0)
    assert report.no_return["front"].source == "--max-range"
    assert report.no_return_readings["front"] == 0
    assert float(scans(tmp_path / "a.mcap").max()) == pytest.approx(NO_RETURN)


@pytest.mark.parametrize("share", [0.0, 0.001])
def test_a_log_without_a_clear_maximum_detects_nothing(tmp_path: Path, share: float) -> None:
    # no reading at the no-return value, or too few (0.1 % < 0.5 %) to tell it from a wall
    text, _ = carmen_log(share=share, no_return=NO_RETURN if share else None)
    (tmp_path / "a.log").write_text(text)
    report = import_carmen(tmp_path / "a.log", tmp_path / "a.mcap")
    nr = report.no_return["front"]
    assert (nr.source, nr.range_m) == ("default", 80.0)
    assert report.no_return_readings["front"] == 0


def test_a_peak_among_many_nearby_values_is_not_a_no_return_value(tmp_path: Path) -> None:
    """The largest value holds many readings, but so do values just below it: a far wall."""
    lines = ["# CARMEN Logfile"]
    rng = np.random.default_rng(1)
    for k in range(40):
        r = rng.uniform(0.5, 20.0, 180)
        r[:60] = 30.0 - 0.01 * (np.arange(60) % 3)  # 30.00, 29.99, 29.98 alike
        text = " ".join(f"{v:.2f}" for v in r)
        lines.append(f"FLASER 180 {text} 0 0 0 1 1 0.5 {10 + k} host {10 + k}")
    (tmp_path / "a.log").write_text("\n".join(lines) + "\n")
    report = import_carmen(tmp_path / "a.log", tmp_path / "a.mcap")
    assert report.no_return["front"].source == "default"


def test_plain_odometry_poses_are_warned_about(tmp_path: Path) -> None:
    for name, kwargs, warned in [
        ("raw", {"corrected": False}, True),
        ("corrected", {"corrected": True}, False),
        ("truepos", {"corrected": False, "truepos": True}, False),
        # a corrected log that overwrote the FLASER odometry fields too: the ODOM lines tell
        ("overwritten", {"corrected": True, "odom_fields_corrected": True}, False),
    ]:
        text, _ = carmen_log(**kwargs)
        src = tmp_path / f"{name}.clf"
        src.write_text(text)
        result = CliRunner().invoke(
            cli, ["import", "carmen", str(src), "-o", str(tmp_path / f"{name}.mcap")]
        )
        assert result.exit_code == 0, result.output
        assert ("plain odometry" in result.stderr) is warned, name
        assert ("correct the poses with a SLAM tool first" in result.stderr) is warned
    # gmapping rewrites the poses, their odometry fields and the ODOM lines alike (the shipped
    # corrected Intel log): its NEFF lines say a SLAM tool wrote the log
    text, _ = carmen_log(corrected=False)
    lines = text.splitlines()
    lines.insert(3, "NEFF 29.5 0.0 host 0.0")
    src = tmp_path / "gmapping.clf"
    src.write_text("\n".join(lines) + "\n")
    result = CliRunner().invoke(cli, ["import", "carmen", str(src), "-o", str(tmp_path / "g.mcap")])
    assert result.exit_code == 0, result.output
    assert "plain odometry" not in result.stderr


def test_build_grid_counts_the_no_return_readings_as_max_range(tmp_path: Path) -> None:
    text, hits = carmen_log()
    (tmp_path / "a.log").write_text(text)
    runner = CliRunner()
    imported = runner.invoke(
        cli, ["import", "carmen", str(tmp_path / "a.log"), "-o", str(tmp_path / "a.mcap")]
    )
    assert imported.exit_code == 0, imported.output
    assert "front laser no-return range 51.15 m (detected" in imported.stderr
    built = runner.invoke(
        cli,
        [
            "build-grid",
            str(tmp_path / "a.mcap"),
            "--sensor",
            "laser",
            "-o",
            str(tmp_path / "g.npz"),
            "--json",
        ],
    )
    assert built.exit_code == 0, built.output
    health = json.loads(built.stdout)["health"]["laser"]
    assert health["max_range"] == hits
    assert math.isclose(health["share"]["max_range"], hits / (60 * 180), rel_tol=1e-3)
