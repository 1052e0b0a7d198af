"""occfuse run: validation, skipping unchanged jobs, parallel and Dask execution, the main job."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from occfuse import __version__
from occfuse.cli.main import cli
from occfuse.errors import ConfigError
from occfuse.pipeline import jobs as pipeline
from occfuse.pipeline.config import load_pipeline
from occfuse.pipeline.run import run_pipeline

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"

SMALL = f"""
name: small
inputs:
  situations:
    normal:
      log: {SAMPLES}/normal.mcap
      pattern: {SAMPLES}/normal.pattern.npz
      start: [1.2, 5.2]
      goal: [5.2, 7.6]
    low:
      log: {SAMPLES}/low_obstacles.mcap
      pattern: {SAMPLES}/low_obstacles.pattern.npz
      start: [0.8, 2.0]
      goal: [5.2, 1.6]
stages:
  build-grid: {{resolution: 0.1}}
  plan: {{robot_radius: 0.2, safe_distance: 0.3}}
matrix:
  situations: [normal, low]
  methods:
    - {{label: laser, sensors: [laser]}}
    - {{label: filtered, sensors: [sonar, laser], method: two-grid-filtered-acc}}
"""


def write(tmp_path: Path, text: str, name: str = "p.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("stages:", "stagez:"), "unknown key stagez"),
        (
            ("situations: [normal, low]", "situations: [normal, attic]"),
            r"matrix.situations\[1\]: 'attic' is not declared",
        ),
        (("normal.pattern.npz", "nope.pattern.npz"), r"inputs.situations.normal.pattern: no such"),
        (("robot_radius: 0.2", "robot_radius: big"), "stages.plan.robot_radius: expected float"),
        (("label: filtered", "label: laser"), "label 'laser' used twice"),
    ],
)
def test_bad_pipelines_name_the_key(tmp_path: Path, change: tuple[str, str], message: str) -> None:
    path = write(tmp_path, SMALL.replace(*change))
    with pytest.raises(ConfigError, match=message):
        load_pipeline(path)
    result = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2 and message.split(":")[0].replace("\\", "") in result.stderr


def manifests(out: Path) -> dict[str, float]:
    return {
        p.parent.relative_to(out).as_posix(): p.stat().st_mtime_ns
        for p in out.glob("jobs/*/*/manifest.json")
    }


@pytest.mark.slow
def test_rerun_skips_everything_and_a_change_reruns_only_what_it_touches(tmp_path: Path) -> None:
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    first = run_pipeline(path, out, workers=2)
    assert (first.ran, first.skipped, first.failures) == (4, 0, [])
    before = manifests(out)
    assert len(before) == 4
    again = run_pipeline(path, out)
    assert (again.ran, again.skipped) == (0, 4)
    assert manifests(out) == before
    # moving the low situation's goal touches its two jobs only
    write(tmp_path, SMALL.replace("goal: [5.2, 1.6]", "goal: [5.1, 1.6]"))
    third = run_pipeline(path, out)
    assert (third.ran, third.skipped) == (2, 2)
    after = manifests(out)
    changed = {k for k in after if after[k] != before[k]}
    assert changed == {"jobs/low/laser", "jobs/low/filtered"}
    manifest = json.loads((out / "jobs/low/laser/manifest.json").read_text())
    assert manifest["status"] == "ok" and manifest["occfuse_version"]
    assert set(manifest["seconds_per_stage"]) == {"build_fuse", "plan", "evaluate"}
    assert len(manifest["inputs"]["log"]["sha256"]) == 64
    assert manifest["effective_config"]["stages"]["plan"]["robot_radius"] == 0.2
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert len(rows) == 4 and {r["situation"] for r in rows} == {"normal", "low"}
    for name in ("table.md", "montage_normal.png", "montage_low.png", "potential_low.png"):
        assert (out / name).exists(), name
    assert manifest["code"] == pipeline.code_identity()

    def refuse(name: str) -> None:
        raise ValueError(f"{name} is not JSON")

    for doc in out.glob("jobs/*/*/*.json"):  # strict JSON: a missing number is null, not NaN
        json.loads(doc.read_text(), parse_constant=refuse)


def test_other_code_reruns_every_job(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A job made by other occfuse code (an upgrade, a local edit) is not reused."""
    path = write(
        tmp_path,
        SMALL.replace(
            "    - {label: filtered, sensors: [sonar, laser], method: two-grid-filtered-acc}\n", ""
        ),
    )
    out = tmp_path / "out"
    assert run_pipeline(path, out).ran == 2
    identity = pipeline.code_identity()
    assert identity.startswith(__version__ + "+") and len(identity) == len(__version__) + 13
    monkeypatch.setattr(pipeline, "code_identity", lambda: __version__ + "+000000000000")
    again = run_pipeline(path, out)
    assert (again.ran, again.skipped) == (2, 0)


@pytest.mark.slow
def test_a_failing_job_does_not_stop_the_others(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\0" * 64)  # an MCAP magic, then damage
    text = SMALL.replace(f"{SAMPLES}/low_obstacles.mcap", str(bad))
    path = write(tmp_path, text)
    result = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 1
    assert result.stderr.count("failed: ") == 2
    assert "bad.mcap" in result.stderr
    table = (tmp_path / "out" / "table.md").read_text()
    assert table.count("failed") == 2 and "| laser |" in table


def test_a_camera_method_without_a_camera_file_stops_before_any_job(tmp_path: Path) -> None:
    text = SMALL.replace(
        "    - {label: laser, sensors: [laser]}",
        "    - {label: laser, sensors: [laser]}\n    - {label: camera, sensors: [camera]}",
    )  # no camera file given
    path = write(tmp_path, text)
    result = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "matrix.methods[1].sensors" in result.stderr
    assert "inputs.calibration.camera" in result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_dask_local_cluster_runs_the_same_jobs(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    path = write(tmp_path, SMALL)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        summary = run_pipeline(path, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert (summary.ran, summary.failures) == (4, [])
    local = run_pipeline(path, tmp_path / "local")
    for job in ("normal/laser", "low/filtered"):
        a = json.loads((tmp_path / "dask" / "jobs" / job / "metrics.json").read_text())
        b = json.loads((tmp_path / "local" / "jobs" / job / "metrics.json").read_text())
        assert a["safety"] == b["safety"]
    del local


def test_unreachable_scheduler_is_a_usage_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    distributed = pytest.importorskip("distributed")
    real_client = distributed.Client

    def client(address: str, *args: object, **kwargs: object) -> object:
        """occfuse's Client(address, timeout=...), giving up after 1 s instead."""
        return real_client(address, *args, **{**kwargs, "timeout": 1})

    monkeypatch.setattr(distributed, "Client", client)
    path = write(tmp_path, SMALL)
    result = CliRunner().invoke(
        cli, ["run", str(path), "-o", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:1"]
    )
    assert result.exit_code == 2 and "Dask scheduler" in result.stderr


@pytest.fixture(scope="module")
def table1(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], dict]:
    out = tmp_path_factory.mktemp("table1")
    summary = run_pipeline(ROOT / "configs" / "paper-table1.yaml", out, workers=2)
    assert summary.failures == []
    rows = {}
    for r in csv.DictReader((out / "table.csv").open()):
        rows[(r["method"], r["situation"])] = r
    shutil.rmtree(out / "cache")
    return rows


def min_safety(rows: dict, method: str, situation: str) -> float:
    value = rows[(method, situation)]["min_safety_cells"]
    return float(value) if value else math.nan  # no path: nan


def ok(rows: dict, method: str, situation: str, radius_cells: float = 2.0) -> bool:
    return min_safety(rows, method, situation) >= radius_cells  # nan (no path) is not ok


@pytest.mark.slow
def test_table1_shows_the_papers_findings(table1: dict) -> None:
    assert not ok(table1, "laser", "low_obstacles")  # the laser collides with the low boxes
    assert not ok(table1, "sonar", "doorway")  # the sonar fails at the doorway
    best = "sonar+laser, two grids and filtration, different accuracy"
    for situation in ("normal", "doorway", "low_obstacles"):
        assert ok(table1, best, situation), situation
    assert ok(table1, "camera+sonar, one grid", "low_obstacles")


@pytest.mark.slow
def test_our_method_is_at_least_as_safe_as_the_papers_best(table1: dict) -> None:
    ours = "ours: occfuse-evidence, sonar+laser"
    best = "sonar+laser, two grids and filtration, different accuracy"
    for situation in ("normal", "doorway", "low_obstacles"):
        assert min_safety(table1, ours, situation) >= min_safety(table1, best, situation) - 1e-9
