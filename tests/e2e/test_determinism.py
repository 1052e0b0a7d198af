"""Outputs are deterministic: the same inputs and parameters give byte-identical ``.npz`` files.

Each command runs twice in its own Python process, with a different ``PYTHONHASHSEED`` each
time, so that an order taken from a ``set`` or a ``dict`` of hashed keys, a time stamp or a
random number in an output (its grid or its ``meta``) shows up as a difference. The logs are
given by the same relative path in both runs, because ``meta`` records the input path.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"
OFFICE = ROOT / "configs" / "worlds" / "office.yaml"

pytestmark = pytest.mark.slow  # every case runs occfuse twice, in processes of its own


def occfuse(cwd: Path, hash_seed: int, *args: str | Path) -> None:
    """Run ``python -m occfuse.cli.main ARGS`` in ``cwd``; fail the test on a non-zero exit."""
    env = {
        **os.environ,
        "PYTHONHASHSEED": str(hash_seed),
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    proc = subprocess.run(
        [sys.executable, "-m", "occfuse.cli.main", *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr


def twice(tmp_path: Path, *args: str | Path, output: str = "out.npz") -> tuple[bytes, bytes]:
    """The bytes of ``output`` written by two runs of the same command (other hash seeds)."""
    got = []
    for run, seed in (("a", 1), ("b", 2)):
        folder = tmp_path / run
        folder.mkdir(parents=True)
        occfuse(folder, seed, *args, "-o", output)
        got.append((folder / output).read_bytes())
    return got[0], got[1]


def test_build_grid_laser_is_byte_identical(tmp_path: Path) -> None:
    a, b = twice(
        tmp_path, "build-grid", SAMPLES / "normal.mcap", "--sensor", "laser", "--resolution", "0.1"
    )
    assert a == b


@pytest.fixture(scope="module")
def filtered_sonar(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bytes, bytes]:
    """The doorway's filtered sonar grid built twice: the first run's file and both bytes.

    The fuse test below reads the first run's file as its ``sonar_f.npz`` input.
    """
    tmp = tmp_path_factory.mktemp("filtered_sonar")
    a, b = twice(
        tmp,
        "build-grid",
        SAMPLES / "doorway.mcap",
        "--sensor",
        "sonar",
        "--filter-sonar-with-laser",
        "--resolution",
        "0.1",
        output="sonar_f.npz",
    )
    return tmp / "a" / "sonar_f.npz", a, b


def test_build_grid_filtered_sonar_is_byte_identical(
    filtered_sonar: tuple[Path, bytes, bytes],
) -> None:
    _, a, b = filtered_sonar
    assert a == b


def test_build_grid_camera_is_byte_identical(tmp_path: Path) -> None:
    a, b = twice(
        tmp_path,
        "build-grid",
        SAMPLES / "low_obstacles.mcap",
        "--sensor",
        "camera",
        "--camera",
        SAMPLES / "low_obstacles.truth.yaml",
        "--resolution",
        "0.1",
    )
    assert a == b


def test_fuse_of_grids_and_of_a_log_is_byte_identical(
    tmp_path: Path, filtered_sonar: tuple[Path, bytes, bytes]
) -> None:
    grids = tmp_path / "grids"
    grids.mkdir()
    log = SAMPLES / "doorway.mcap"
    # the filtered sonar grid as build-grid writes it (the fixture's first run)
    shutil.copyfile(filtered_sonar[0], grids / "sonar_f.npz")
    occfuse(
        grids, 0, "build-grid", log, "--sensor", "laser", "--resolution", "0.1", "-o", "laser.npz"
    )
    a, b = twice(
        tmp_path / "from_grids",
        "fuse",
        grids / "sonar_f.npz",
        grids / "laser.npz",
        "--method",
        "two-grid-filtered-acc",
    )
    assert a == b, "fuse from grids"
    config = tmp_path / "coarse.yaml"
    config.write_text("grid: {resolution: 0.1}\n")
    a, b = twice(
        tmp_path / "from_log",
        "fuse",
        log,
        "--sensors",
        "sonar,laser",
        "--method",
        "occfuse-evidence",
        "--layers",
        "-c",
        config,
    )
    assert a == b, "fuse from a log"


def test_simulated_grids_are_byte_identical(tmp_path: Path) -> None:
    world = tmp_path / "w.yaml"
    world.write_text(
        f"extends: {OFFICE}\nrobot:\n  start: [1.0, 1.0, 0.0]\n"
        "  waypoints: [[2.5, 1.0]]\n  duration: 4.0\n"
    )
    outputs = {}
    for run, seed in (("a", 1), ("b", 2)):
        folder = tmp_path / run
        folder.mkdir()
        occfuse(folder, seed, "simulate", world, "--seed", "7", "-o", "sim.mcap")
        occfuse(
            folder,
            seed,
            "build-grid",
            "sim.mcap",
            "--sensor",
            "sonar",
            "--sensor",
            "laser",
            "--resolution",
            "0.1",
            "-o",
            "grid.npz",
        )
        outputs[run] = {
            name: (folder / name).read_bytes()
            for name in ("sim.pattern.npz", "sim.pattern.yaml", "sim.pattern.pgm", "grid.npz")
        }
    for name, data in outputs["a"].items():
        assert data == outputs["b"][name], name
