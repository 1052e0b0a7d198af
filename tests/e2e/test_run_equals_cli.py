"""``occfuse run`` and the chain of commands it stands for write the same files, byte for byte.

A job calls the stage functions the commands call (build-grid or fuse, then plan, then
evaluate), so its grid, path and metrics files are those the commands write.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from occfuse.cli.main import cli

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
LOG = SAMPLES / "doorway.mcap"
PATTERN = SAMPLES / "doorway.pattern.npz"
START, GOAL = "3.0,3.0", "3.0,7.2"

PIPELINE = f"""
name: same
inputs:
  situations:
    door: {{log: {LOG}, pattern: {PATTERN}, start: [3.0, 3.0], goal: [3.0, 7.2]}}
stages:
  build-grid: {{resolution: 0.1}}
  plan: {{robot_radius: 0.2, safe_distance: 0.3, solver: exact}}
  evaluate: {{robot_radius: 0.2, cell_size: 0.1, tolerance: 1}}
matrix:
  situations: [door]
  methods:
    - {{label: filtered, sensors: [sonar, laser], method: two-grid-filtered-acc}}
    - {{label: laser, sensors: [laser]}}
"""
FILES = (
    "grid.npz",
    "grid.png",
    "grid.yaml",
    "path.json",
    "overlay.png",
    "potential.png",
    "metrics.json",
)


def _invoke(args: list[str], codes: tuple[int, ...] = (0,)) -> None:
    result = CliRunner().invoke(cli, args)
    assert result.exit_code in codes, (args, result.output, result.stderr)


def _chain(job: str, grid_args: list[str]) -> None:
    """The commands one job stands for, writing into out/jobs/door/JOB/."""
    d = f"out/jobs/door/{job}"
    Path(d).mkdir(parents=True)
    _invoke([*grid_args, "-c", "build.yaml", "-o", f"{d}/grid.npz", "--png", f"{d}/grid.png"])
    plan = ["plan", f"{d}/grid.npz", "--start", START, "--goal", GOAL, "-o", f"{d}/path.json"]
    plan += ["--robot-radius", "0.2", "--safe-distance", "0.3", "--solver", "exact"]
    _invoke([*plan, "--png", f"{d}/overlay.png", "--potential", f"{d}/potential.png"], (0, 3))
    ev = ["evaluate", f"{d}/path.json", "--pattern", str(PATTERN), "--grid", f"{d}/grid.npz"]
    _invoke([*ev, "--robot-radius", "0.2", "--cell-size", "0.1", "--tolerance", "1"])
    _invoke([*ev, "-o", f"{d}/metrics.json"])


@pytest.mark.slow
def test_a_job_writes_what_the_commands_write(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_dir, cli_dir = tmp_path / "run", tmp_path / "cli"
    run_dir.mkdir()
    cli_dir.mkdir()
    (run_dir / "p.yaml").write_text(PIPELINE)
    monkeypatch.chdir(run_dir)
    _invoke(["run", "p.yaml", "-o", "out"])

    monkeypatch.chdir(cli_dir)
    (cli_dir / "build.yaml").write_text("grid: {resolution: 0.1}\n")
    _chain("laser", ["build-grid", str(LOG), "--sensor", "laser"])
    fuse = ["fuse", str(LOG), "--sensors", "sonar,laser", "--method", "two-grid-filtered-acc"]
    _chain("filtered", fuse)

    for job in ("laser", "filtered"):
        for name in FILES:
            a = run_dir / "out/jobs/door" / job / name
            b = cli_dir / "out/jobs/door" / job / name
            assert a.read_bytes() == b.read_bytes(), f"{job}/{name} differs"
