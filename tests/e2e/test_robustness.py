"""Sensor faults: the fault worlds, per-sensor health that shows a fault, and the fusion claim.

Two fault logs are simulated into a temporary folder (the doorway drive with the laser blind on
the way up, and with the laser topic dropped for 20 s) and a reduced ``configs/robustness.yaml``
(the same stages, three of its methods) runs on them.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from occfuse.pipeline.config import load_pipeline
from occfuse.pipeline.run import run_pipeline
from occfuse.sim.world import load_world
from occfuse.stages.build_config import BuildConfig, GridSection
from occfuse.stages.build_grid import build_grid
from occfuse.stages.fault_samples import FAULT_LOGS, write_fault_logs

ROOT = Path(__file__).resolve().parents[2]
FAULTS = ROOT / "configs" / "worlds" / "faults"
CONFIG = ROOT / "configs" / "robustness.yaml"
SITUATIONS = {
    "laser_blind_once": "doorway_laser_maxrange_once",
    "laser_dropout": "doorway_laser_dropout",
}
BEST = "sonar+laser, two grids and filtration, different accuracy"
OURS = "ours: occfuse-evidence, sonar+laser"
RADIUS_CELLS = 2.0


def test_every_fault_world_loads_and_has_a_log() -> None:
    files = sorted(p.name for p in FAULTS.glob("*.yaml"))
    assert files == sorted(FAULT_LOGS.values())
    for name in files:
        world = load_world(FAULTS / name)
        assert world.faults and world.name == Path(name).stem
    doc = yaml.safe_load(CONFIG.read_text())
    logs = {Path(s["log"]).name for s in doc["inputs"]["situations"].values()}
    assert logs == {f"{name}.mcap" for name in FAULT_LOGS}


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fault_logs")
    write_fault_logs(out, names=list(SITUATIONS.values()))
    return out


def laser_health(log: Path) -> dict[str, Any]:
    config = BuildConfig(grid=GridSection(resolution=0.1))
    return build_grid(log, ["laser"], config).health["laser"].as_dict()


@pytest.mark.slow
def test_health_shows_the_laser_faults(logs: Path) -> None:
    normal = laser_health(ROOT / "sample_logs" / "doorway.mcap")
    blind = laser_health(logs / "doorway_laser_maxrange_once.mcap")
    dropped = laser_health(logs / "doorway_laser_dropout.mcap")
    assert normal["max_range"] / normal["readings"] < 0.02
    # 10 s of 181-beam scans at 10 Hz read max range: 100 blind scans, 18,100 of some 120,000
    # readings, skipped as blind and reported so
    assert blind["blind_scans"] == pytest.approx(100, abs=2)
    assert blind["share"]["blind"] > 0.14
    assert "blind" not in normal
    assert blind["messages"] == normal["messages"]
    # 20 s of a 10 Hz topic missing
    assert normal["messages"] - dropped["messages"] == pytest.approx(200, abs=2)


@pytest.fixture(scope="module")
def table(logs: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], float]:
    """min safety (cells; nan: no path) by (method, situation) of the reduced robustness run."""
    doc = yaml.safe_load(CONFIG.read_text())
    sits = doc["inputs"]["situations"]
    doc["inputs"]["situations"] = {
        k: {**sits[k], "log": str(logs / f"{v}.mcap"), "pattern": str(logs / f"{v}.pattern.npz")}
        for k, v in SITUATIONS.items()
    }
    cal = doc["inputs"]["calibration"]
    cal["camera"] = str((CONFIG.parent / cal["camera"]).resolve())
    doc.pop("output", None)
    doc["matrix"]["situations"] = list(SITUATIONS)
    doc["matrix"]["methods"] = [
        m for m in doc["matrix"]["methods"] if m["label"] in ("laser", BEST, OURS)
    ]
    tmp = tmp_path_factory.mktemp("robustness")
    path = tmp / "robustness.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    load_pipeline(path)
    summary = run_pipeline(path, tmp / "out", workers=2)
    assert summary.failures == []
    rows = {}
    for r in csv.DictReader((tmp / "out" / "table.csv").open()):
        value = r["min_safety_cells"]
        rows[(r["method"], r["situation"])] = float(value) if value else math.nan
    return rows


@pytest.mark.slow
def test_fusion_keeps_the_robot_clear_when_the_laser_topic_drops(table: dict) -> None:
    for method in ("laser", BEST, OURS):
        assert table[(method, "laser_dropout")] >= RADIUS_CELLS, method


@pytest.mark.slow
def test_our_fusion_keeps_the_robot_clear_when_the_laser_is_blind_once(table: dict) -> None:
    assert table[(OURS, "laser_blind_once")] >= RADIUS_CELLS


@pytest.mark.slow
def test_the_papers_best_fusion_when_the_laser_is_blind_once(table: dict) -> None:
    # holds since build-grid skips blind scans (LaserModel.blind_fraction); with
    # blind_fraction 1.0 the blind scans wipe the wall and this fails (see robustness.yaml)
    assert table[(BEST, "laser_blind_once")] >= RADIUS_CELLS  # nan (no path) fails too
