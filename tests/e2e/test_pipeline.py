"""occfuse run: validation, skipping unchanged jobs, parallel and Dask execution, the main job."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from occfuse import __version__
from occfuse.cli.main import cli
from occfuse.errors import ConfigError
from occfuse.pipeline import jobs as pipeline
from occfuse.pipeline.config import load_pipeline
from occfuse.pipeline.execute import JobOutcome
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


@pytest.mark.parametrize("jobs", ["0", "1025", "99999999999999999999999999"])
def test_absurd_worker_counts_are_usage_errors(tmp_path: Path, jobs: str) -> None:
    path = write(tmp_path, SMALL)
    result = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "o"), "-j", jobs])
    assert result.exit_code == 2 and "1<=x<=1024" in result.stderr, result.stderr
    assert not (tmp_path / "o").exists()


def test_no_more_workers_than_jobs(monkeypatch: pytest.MonkeyPatch) -> None:
    from concurrent import futures

    from occfuse.pipeline import execute

    made: list[int] = []
    real = futures.ProcessPoolExecutor

    def pool(max_workers: int, **kwargs: Any) -> futures.ProcessPoolExecutor:
        made.append(max_workers)
        return real(max_workers, **kwargs)

    monkeypatch.setattr(futures, "ProcessPoolExecutor", pool)
    todo = [pipeline.Job(f"s{i}", {"label": "m"}, {}, {}, "") for i in range(3)]
    out = list(execute._dispatch(todo, 1000, None, _ok))
    assert made == [3] and sorted(o.name for o in out) == [j.name for j in todo]


def _ok(job: pipeline.Job) -> JobOutcome:
    return JobOutcome(job.name, "ok")


DIAMETER_CELLS = 4.0  # the paper's criterion: a usable grid keeps the robot's diameter
OURS = (
    "ours: occfuse-evidence, sonar+laser",
    "ours: occfuse-evidence, camera+sonar",
    "ours: occfuse-evidence, sonar+laser+camera",
)
COLUMNS = ("normal", "doorway", "low_obstacles")
PAPER_COLUMN = {"normal": "normal env.", "doorway": "doorways", "low_obstacles": "low obstacles"}


def run_table(config: Path, out: Path) -> tuple[dict[tuple[str, str], dict], str]:
    summary = run_pipeline(config, out, workers=2)
    assert summary.failures == []
    rows = {}
    for r in csv.DictReader((out / "table.csv").open()):
        rows[(r["method"], r["situation"])] = r
    shutil.rmtree(out / "cache")
    return rows, (out / "table.md").read_text()


@pytest.fixture(scope="module")
def table1_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, str]:
    return run_table(ROOT / "configs" / "paper-table1.yaml", tmp_path_factory.mktemp("table1"))


@pytest.fixture(scope="module")
def table1(table1_run: tuple[dict, str]) -> dict[tuple[str, str], dict]:
    return table1_run[0]


def min_safety(rows: dict, method: str, situation: str) -> float:
    value = rows[(method, situation)]["min_safety_cells"]
    return float(value) if value else math.nan  # no path: nan


def ok(rows: dict, method: str, situation: str, radius_cells: float = 2.0) -> bool:
    return min_safety(rows, method, situation) >= radius_cells  # nan (no path) is not ok


def usable(rows: dict, method: str, situation: str) -> bool:
    """The paper's verdict on our grid: minimum safety >= the diameter (no path fails)."""
    return ok(rows, method, situation, DIAMETER_CELLS - 1e-9)


def disagreements(rows: dict) -> set[tuple[str, str]]:
    """Cells of Table I whose verdict (the paper's criterion) differs from the paper's."""
    from occfuse.pipeline.report import PAPER_TABLE1

    return {
        (method, s)
        for method, cols in PAPER_TABLE1.items()
        for s in COLUMNS
        if usable(rows, method, s) != (cols[PAPER_COLUMN[s]][0] >= DIAMETER_CELLS)
    }


@pytest.mark.slow
def test_table1_shows_the_papers_findings(table1: dict) -> None:
    assert not ok(table1, "laser", "low_obstacles")  # the laser collides with the low boxes
    assert not ok(table1, "sonar", "doorway")  # the sonar fails at the doorway
    best = "sonar+laser, two grids and filtration, different accuracy"
    for situation in COLUMNS:
        assert usable(table1, best, situation), situation
    assert ok(table1, "camera+sonar, one grid", "low_obstacles")
    # the camera alone and both one-grid sonar+laser rows cross the door (the paper's 7 cells)
    for method in ("camera", "sonar+laser, one grid", "sonar+laser, one grid and filtration"):
        assert usable(table1, method, "doorway"), method


def test_table1_agrees_with_the_paper_in_29_of_36_cells(table1_run: tuple[dict, str]) -> None:
    rows, md = table1_run
    assert "**Agreement with the paper: 29 of 36 cells.**" in md
    assert disagreements(rows) == {
        # the sonar's arc from a corner at the edge of its cone lies over the start or goal
        ("sonar", "normal"),
        ("sonar+laser, two grids", "normal"),
        ("sonar+laser, two grids, different accuracy", "normal"),
        ("camera+sonar, two grids, different accuracy", "normal"),
        # the door narrowed by the sonar's arc and the camera's depth blur
        ("camera+sonar, one grid", "doorway"),
        # better than the paper
        ("sonar+laser, one grid", "low_obstacles"),
        ("sonar+laser, two grids and filtration", "normal"),
    }


SAME_SAFETY_CELLS = 0.05
"""Safety values closer than this (5 mm in 10 cm cells, a tenth of a pattern cell) are equal:
the samples of two paths that keep the same distance lie at other points of the pattern's
cells (5.75 and 5.755 cells, 0.5 mm apart, print as 5.7 and 5.8)."""


def shortfalls(rows: dict, variants: tuple[str, ...] = OURS) -> set[tuple[str, str]]:
    """The given variants of our method pass every column (asserted), and the three-sensor
    variant is at least as safe as sonar+laser (asserted); returned: the (variant, column)
    where a variant is less safe than the best paper row there."""
    from occfuse.pipeline.report import PAPER_TABLE1

    short = set()
    for situation in COLUMNS:
        best = max(
            (min_safety(rows, m, situation) for m in PAPER_TABLE1),
            key=lambda v: -math.inf if math.isnan(v) else v,
        )
        for ours in variants:
            assert usable(rows, ours, situation), (ours, situation)
            if min_safety(rows, ours, situation) < best - SAME_SAFETY_CELLS:
                short.add((ours, situation))
        three, two = OURS[2], OURS[0]
        assert min_safety(rows, three, situation) >= (
            min_safety(rows, two, situation) - SAME_SAFETY_CELLS
        )
    return short


@pytest.mark.slow
def test_our_method_is_at_least_as_safe_as_the_papers_best(table1: dict) -> None:
    """Every column, with every sensor set, as safe as the best paper row (camera+sonar in the
    doorway 5.24 cells against 5.25; 5.18 while the camera's band reached a cell in front of
    each face)."""
    assert shortfalls(table1) == set()
    assert min_safety(table1, OURS[1], "doorway") > min_safety(table1, "camera", "doorway") - 0.1


def building_table(tmp_path: Path, config: str, world: str) -> tuple[dict, str]:
    """``configs/CONFIG.yaml`` run on its logs, simulated here from ``WORLD_<situation>.yaml``
    (seed 0, as README says): the table's rows and its markdown."""
    from occfuse.stages.simulate import simulate_file

    logs = tmp_path / "logs"
    logs.mkdir()
    for situation in ("normal", "doorway", "low_obstacles"):
        name = f"{world}_{situation}"
        simulate_file(ROOT / "configs" / "worlds" / f"{name}.yaml", logs / f"{name}.mcap", 0)
    text = (ROOT / "configs" / f"{config}.yaml").read_text()
    text = text.replace(f"../out/{config}/logs/", f"{logs}/")
    text = text.replace("../sample_logs/", f"{SAMPLES}/")
    text = text.replace(f"output: ../out/{config}", f"output: {tmp_path / 'out'}")
    return run_table(write(tmp_path, text, f"{config}.yaml"), tmp_path / "out")


def check_headline_findings(rows: dict) -> None:
    """The laser alone fails at the low obstacles (in the lab its path passes 0.33 m from a
    crate's centre: no collision, but below the diameter), the sonar alone fails at the door,
    and sonar+laser in two grids with filtration and different accuracy passes everywhere."""
    assert not usable(rows, "laser", "low_obstacles")
    assert not usable(rows, "sonar", "doorway")
    for situation in COLUMNS:
        assert usable(rows, "sonar+laser, two grids and filtration, different accuracy", situation)


@pytest.mark.slow
def test_the_findings_hold_in_a_second_building(tmp_path: Path) -> None:
    """The lab of configs/worlds/lab.yaml, its logs simulated here, the same matrix."""
    rows, md = building_table(tmp_path, "second-building", "lab")
    check_headline_findings(rows)
    # as safe as the best paper row everywhere (camera+sonar at the door 4.75 cells, the laser's)
    assert shortfalls(rows) == set()
    assert len(disagreements(rows)) <= 6 and "Agreement with the paper: 30 of 36" in md


@pytest.mark.slow
def test_the_findings_in_a_third_building(tmp_path: Path) -> None:
    """The corridor of configs/worlds/corridor.yaml: what holds there (README says what not)."""
    rows, md = building_table(tmp_path, "third-building", "corridor")
    check_headline_findings(rows)
    # every column with every sensor set, below the best paper row in three (README)
    assert shortfalls(rows) == {
        (OURS[1], "doorway"),  # 4.52 cells, the laser 4.96 (README)
        (OURS[0], "low_obstacles"),
        (OURS[2], "low_obstacles"),
    }
    assert "Agreement with the paper: 27 of 36" in md
