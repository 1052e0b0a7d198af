"""occfuse evaluate on a hand-made corridor with known clearances."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.core.grid import Grid, GridSpec
from occfuse.core.planning.planner import PlanParams, plan
from occfuse.io.grids import save_grid
from occfuse.io.paths import path_document, write_path_json


def corridor(tmp_path: Path) -> tuple[Path, Path, Path]:
    """A 1.0 m wide corridor (walls at rows 0 and 21 of 5 cm cells), a path planned along it."""
    occ = np.zeros((22, 80), np.float32)
    occ[0, :] = occ[-1, :] = 1.0
    occ[:, 0] = occ[:, -1] = 1.0
    spec = GridSpec((0.0, 0.0), 0.05, occ.shape)
    grid = Grid(occ, spec)
    pattern = tmp_path / "pattern.npz"
    save_grid(grid, pattern)
    result = plan(occ, 0.05, (11, 5), (11, 70), PlanParams(robot_radius_m=0.2, safe_distance_m=0.2))
    assert result.found
    path = tmp_path / "path.json"
    write_path_json(path, path_document(result, spec, (0.275, 0.575), (3.525, 0.575)))
    return path, pattern, tmp_path / "grid.npz"


def test_evaluate_reports_hand_computed_safety(tmp_path: Path) -> None:
    path, pattern, _ = corridor(tmp_path)
    result = CliRunner().invoke(
        cli, ["evaluate", str(path), "--pattern", str(pattern), "--json", "--cell-size", "0.05"]
    )
    assert result.exit_code == 0, result.output
    s = json.loads(result.stdout)["safety"]
    doc = json.loads(path.read_text())
    rows = np.array(doc["waypoints"]["cells"])[:, 0]
    # the harmonic field's ridge runs down the middle: rows 10 or 11, 10 cells from a wall
    assert set(rows[5:-5]) <= {10, 11}
    assert s["found"] and s["min_cells"] >= 5 - 1e-9  # the end cells are 5 from the end walls
    assert s["avg_cells"] == pytest.approx(10.0, abs=0.6)
    assert not s["collision"]


def test_evaluate_with_grid_and_errors(tmp_path: Path) -> None:
    path, pattern, grid = corridor(tmp_path)
    save_grid(Grid(np.full((22, 80), 0.5, np.float32), GridSpec((0.0, 0.0), 0.05, (22, 80))), grid)
    result = CliRunner().invoke(
        cli, ["evaluate", str(path), "--pattern", str(pattern), "--grid", str(grid), "--json"]
    )
    assert result.exit_code == 0
    q = json.loads(result.stdout)["grid_quality"]
    assert q["coverage"] == 0.0 and q["tp"] == 0
    table = CliRunner().invoke(cli, ["evaluate", str(path), "--pattern", str(pattern)])
    assert table.exit_code == 0 and "min safety" in table.stdout
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    result = CliRunner().invoke(cli, ["evaluate", str(bad), "--pattern", str(pattern)])
    assert result.exit_code == 1 and "not an occfuse path" in result.stderr


def test_grids_and_paths_that_do_not_fit_the_pattern_are_refused(tmp_path: Path) -> None:
    path, pattern, grid = corridor(tmp_path)
    occ = np.zeros((22, 80), np.float32)
    # a grid of another map: 100 m away, so nothing overlaps
    save_grid(Grid(occ, GridSpec((100.0, 100.0), 0.05, occ.shape)), grid)
    result = CliRunner().invoke(
        cli, ["evaluate", str(path), "--pattern", str(pattern), "--grid", str(grid)]
    )
    assert result.exit_code == 1
    assert "does not overlap the pattern" in result.stderr and str(grid) in result.stderr
    assert "Traceback" not in result.output
    # a grid in another frame
    other = tmp_path / "odom.npz"
    save_grid(Grid(occ, GridSpec((0.0, 0.0), 0.05, occ.shape), frame_id="odom"), other)
    result = CliRunner().invoke(
        cli, ["evaluate", str(path), "--pattern", str(pattern), "--grid", str(other)]
    )
    assert result.exit_code == 1 and "frame 'odom' differs" in result.stderr
    # a path wholly outside the pattern, and one partly outside (scored, with a warning)
    doc = json.loads(path.read_text())
    far = json.loads(path.read_text())
    far["waypoints"]["world_m"] = [[x + 50.0, y] for x, y in doc["waypoints"]["world_m"]]
    far_path = tmp_path / "far.json"
    write_path_json(far_path, far)
    result = CliRunner().invoke(cli, ["evaluate", str(far_path), "--pattern", str(pattern)])
    assert result.exit_code == 1 and "every waypoint lies outside the pattern" in result.stderr
    part = json.loads(path.read_text())
    n = len(part["waypoints"]["world_m"])
    part["waypoints"]["world_m"] = [[x - 2.0, y] for x, y in doc["waypoints"]["world_m"]]
    outside = sum(x - 2.0 < 0.0 for x, _ in doc["waypoints"]["world_m"])
    part_path = tmp_path / "part.json"
    write_path_json(part_path, part)
    result = CliRunner().invoke(
        cli, ["evaluate", str(part_path), "--pattern", str(pattern), "--json"]
    )
    assert result.exit_code == 0, result.output
    assert f"{outside} of {n} waypoints lie outside the pattern" in result.stderr
    out = json.loads(result.stdout)
    assert out["safety"]["min_cells"] == 0.0 and out["safety"]["collision"]
    assert len(out["warnings"]) == 1
    odom = json.loads(path.read_text())
    odom["grid"]["frame_id"] = "odom"
    odom_path = tmp_path / "odom.json"
    write_path_json(odom_path, odom)
    result = CliRunner().invoke(cli, ["evaluate", str(odom_path), "--pattern", str(pattern)])
    assert result.exit_code == 1 and "planned in frame 'odom'" in result.stderr


def strict_json(text: str) -> object:
    """Parse as strict JSON readers do: NaN and Infinity are errors."""

    def refuse(name: str) -> object:
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def test_json_output_is_strict_json_with_null_for_missing_numbers(tmp_path: Path) -> None:
    """No obstacle in the pattern: the clearance is infinite; printed as null, not Infinity."""
    path, _, _ = corridor(tmp_path)
    empty = tmp_path / "empty.npz"
    save_grid(Grid(np.zeros((22, 80), np.float32), GridSpec((0.0, 0.0), 0.05, (22, 80))), empty)
    result = CliRunner().invoke(
        cli, ["evaluate", str(path), "--pattern", str(empty), "--grid", str(empty), "--json"]
    )
    assert result.exit_code == 0, result.output
    doc = strict_json(result.stdout)
    assert isinstance(doc, dict)
    assert doc["safety"]["min_cells"] is None and doc["safety"]["found"] is True
    assert doc["grid_quality"]["precision"] is None  # nothing occupied: no precision
    table = CliRunner().invoke(cli, ["evaluate", str(path), "--pattern", str(empty)])
    assert table.exit_code == 0 and "inf cells" in table.stdout
