"""Over- and underexposed camera frames are rejected and reported, ordinary ones are used."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.core.sensors.camera.pipeline import exposure_fault
from occfuse.io.grids import load_grid

ROOT = Path(__file__).resolve().parents[2]


def test_exposure_fault_on_hand_made_frames() -> None:
    limits = (30.0, 230.0)
    assert exposure_fault(np.full((10, 10, 3), 120, np.uint8), limits) is None
    assert exposure_fault(np.full((10, 10, 3), 250, np.uint8), limits) == "overexposed"
    assert exposure_fault(np.full((10, 10, 3), 10, np.uint8), limits) == "underexposed"
    assert exposure_fault(np.full((10, 10, 3), 250, np.uint8), (0.0, 255.0)) is None


def test_sample_frames_are_used_and_faulty_frames_rejected(tmp_path: Path) -> None:
    world = tmp_path / "w.yaml"
    world.write_text(
        f"extends: {ROOT / 'configs' / 'worlds' / 'low_obstacles.yaml'}\n"
        "robot: {duration: 12.0}\n"
        "faults:\n"
        "  - {sensor: camera, kind: overexposed, start: 2.0, end: 4.0}\n"
        "  - {sensor: camera, kind: underexposed, start: 6.0, end: 8.0}\n"
    )
    log = tmp_path / "f.mcap"
    runner = CliRunner()
    assert runner.invoke(cli, ["simulate", str(world), "-o", str(log)]).exit_code == 0
    out = tmp_path / "cam.npz"
    result = runner.invoke(
        cli,
        [
            "build-grid",
            str(log),
            "--sensor",
            "camera",
            "--camera",
            str(ROOT / "sample_logs" / "low_obstacles.truth.yaml"),
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    health = load_grid(out).meta["health"]["camera"]
    # 5 Hz: 10 frames in each 2 s fault window
    assert health["overexposed"] == 10 and health["underexposed"] == 10
    assert health["used"] == health["messages"] - 20
