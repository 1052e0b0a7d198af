"""occfuse simulate from the command line: determinism, faults, preview, calibration pattern."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.io.grids import load_grid
from occfuse.io.logs import LogReader

ROOT = Path(__file__).resolve().parents[2]
OFFICE = ROOT / "configs" / "worlds" / "office.yaml"


def small_world(tmp_path: Path, extra: str = "") -> Path:
    """A 6 s drive in the office with every sensor, plus ``extra`` YAML."""
    path = tmp_path / "w.yaml"
    path.write_text(
        f"extends: {OFFICE}\nrobot:\n  start: [1.0, 1.0, 0.0]\n"
        f"  waypoints: [[2.5, 1.0]]\n  duration: 6.0\n{extra}"
    )
    return path


def run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(cli, list(args))
    return result.exit_code, result.stderr


def messages(path: Path) -> list[tuple[str, int, bytes]]:
    return [(m.topic, m.log_time, m.data) for m in LogReader(path).raw_messages()]


@pytest.mark.slow
def test_same_seed_same_messages_other_seed_other_noise(tmp_path: Path) -> None:
    world = small_world(tmp_path)
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        code, err = run(
            "simulate", str(world), "-o", str(tmp_path / f"{name}.mcap"), "--seed", seed
        )
        assert code == 0, err
    a, b, c = (messages(tmp_path / f"{n}.mcap") for n in "abc")
    assert a == b
    assert [m[:2] for m in a] == [m[:2] for m in c]  # same topics and times ...
    assert a != c  # ... other noise
    assert (tmp_path / "a.pattern.npz").read_bytes() == (tmp_path / "b.pattern.npz").read_bytes()


def test_outputs_beside_the_log_and_the_pattern_loads(tmp_path: Path) -> None:
    world = small_world(tmp_path)
    code, err = run(
        "simulate", str(world), "-o", str(tmp_path / "s.mcap"), "--preview", str(tmp_path / "s.png")
    )
    assert code == 0, err
    names = {p.name for p in tmp_path.iterdir()}
    assert {
        "s.mcap",
        "s.pattern.yaml",
        "s.pattern.pgm",
        "s.pattern.npz",
        "s.truth.yaml",
        "s.png",
    } <= names
    grid = load_grid(tmp_path / "s.pattern.yaml")
    assert grid.spec.resolution_m == 0.05
    assert np.array_equal(grid.occupancy, load_grid(tmp_path / "s.pattern.npz").occupancy)
    sheet = cv2.imread(str(tmp_path / "s.png"))
    assert sheet.shape == (2 * 240, 4 * 320, 3)
    truth = yaml.safe_load((tmp_path / "s.truth.yaml").read_text())
    assert truth["camera"]["width"] == 320 and truth["robot"]["radius"] == 0.2
    code, err = run("simulate", str(world), "-o", str(tmp_path / "s.mcap"))
    assert code == 2 and "--overwrite" in err


def test_faults_show_in_the_log(tmp_path: Path) -> None:
    world = small_world(
        tmp_path,
        "faults:\n"
        "  - {sensor: laser, kind: max_range, start: 1.0, end: 2.0}\n"
        "  - {sensor: sonar, kind: dropout, start: 2.0, end: 3.0}\n"
        "  - {sensor: camera, kind: overexposed, start: 3.0, end: 4.0}\n"
        "  - {sensor: camera, kind: underexposed, start: 4.0, end: 5.0}\n",
    )
    out = tmp_path / "f.mcap"
    assert run("simulate", str(world), "-o", str(out))[0] == 0
    reader = LogReader(out)
    t0 = next(iter(reader.raw_messages("/pose"))).log_time

    def rel(stamp: int) -> float:
        return (stamp - t0) / 1e9

    for _, scan in reader.read("/scan"):
        if 1.0 <= rel(scan.stamp_ns) < 2.0:
            assert np.isinf(scan.ranges).all()
        else:
            assert np.isfinite(scan.ranges).any()
    sonar_times = [rel(r.stamp_ns) for _, r in reader.read("/sonar")]
    assert not any(2.0 <= t < 3.0 for t in sonar_times) and sonar_times
    for _, img in reader.read("/camera/image/compressed"):
        t, mean = rel(img.stamp_ns), float(img.bgr.mean())
        if 3.0 <= t < 4.0:
            assert mean > 200
        elif 4.0 <= t < 5.0:
            assert mean < 40
        else:
            assert 60 < mean < 200


def test_calibration_pattern_and_its_truth(tmp_path: Path) -> None:
    out = tmp_path / "pattern.png"
    code, err = run(
        "simulate",
        "--calibration-pattern",
        str(ROOT / "configs" / "cameras" / "office.yaml"),
        "-o",
        str(out),
    )
    assert code == 0, err
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (240, 320)
    assert 0.1 < (img < 128).mean() < 0.5  # black lines on white
    truth = yaml.safe_load(out.with_suffix(".truth.yaml").read_text())
    assert truth["camera"]["p1"] == 8.0e-7


def test_world_errors_are_usage_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"extends: {OFFICE}\nrobot: {{speed: fast}}\n")
    code, err = run("simulate", str(bad), "-o", str(tmp_path / "x.mcap"))
    assert code == 2 and "robot.speed: expected float" in err and str(bad) in err
    assert not (tmp_path / "x.mcap").exists()
    code, err = run("simulate", "-o", str(tmp_path / "x.mcap"))
    assert code == 2 and "missing WORLD.yaml" in err


def test_a_drive_through_an_obstacle_is_warned_of(tmp_path: Path) -> None:
    # straight through the office's low box a ([1.5, 2.0] x [1.8, 2.2]); a drive beside it is not
    through = tmp_path / "through.yaml"
    through.write_text(
        f"extends: {OFFICE}\nrobot:\n  start: [1.0, 2.0, 0.0]\n  waypoints: [[2.5, 2.0]]\n"
        "  duration: 6.0\n"
    )
    code, err = run("simulate", str(through), "-o", str(tmp_path / "t.mcap"))
    assert code == 0, err
    (line,) = [ln for ln in err.splitlines() if ln.startswith("warning:")]
    assert "drives into obstacle 'low_box_a'" in line and "move the waypoints" in line
    assert (tmp_path / "t.mcap").exists()
    code, err = run("simulate", str(small_world(tmp_path)), "-o", str(tmp_path / "s.mcap"))
    assert code == 0 and "warning" not in err, err


def _limit_files(limit: int) -> Callable[[], None]:
    """For the child: files may not grow past ``limit`` bytes (EFBIG, as a full disk fails)."""

    def limit_files() -> None:
        import resource
        import signal

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return limit_files


@pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX resource limits")
@pytest.mark.parametrize("short", [100, 60_000], ids=["at-the-end", "midway"])  # of the log
def test_a_log_that_cannot_be_written_whole_is_one_line_and_leaves_nothing(
    tmp_path: Path, short: int
) -> None:
    """The write fails while the messages are written, or when the log is finished (its last
    chunk and summary): one line naming the log, exit 1, nothing left."""
    world = small_world(tmp_path)
    code, err = run("simulate", str(world), "-o", str(tmp_path / "whole.mcap"))
    assert code == 0, err
    size = (tmp_path / "whole.mcap").stat().st_size
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.run(
        [sys.executable, "-m", "occfuse.cli.main", "simulate", str(world), "-o", "s.mcap"],
        cwd=out,
        capture_output=True,
        text=True,
        preexec_fn=_limit_files(size - short),
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=120,
    )
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.splitlines() == ["error: s.mcap: cannot write: File too large"]
    assert list(out.iterdir()) == []
