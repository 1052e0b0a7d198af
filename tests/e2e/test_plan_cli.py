"""``occfuse plan`` through click's CliRunner, and the path files it writes."""

from __future__ import annotations

import json
from pathlib import Path

import click
import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from occfuse.cli.main import _Group
from occfuse.cli.plan import plan_command
from occfuse.core.grid import Grid, GridSpec
from occfuse.errors import EXIT_NO_PATH, EXIT_USAGE
from occfuse.io.grids import load_grid, save_grid
from occfuse.io.paths import PathFormatError, read_path_csv, read_path_json

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
DOORWAY = SAMPLES / "doorway.pattern.npz"


@click.group(cls=_Group)
@click.pass_context
def cli(ctx: click.Context) -> None:
    """The real error boundary around the plan command alone."""
    ctx.ensure_object(dict)


cli.add_command(plan_command)


def run(*args: str | Path) -> tuple[int, str]:
    result = CliRunner().invoke(cli, ["plan", *map(str, args)])
    return result.exit_code, result.stderr


def two_rooms(tmp_path: Path, door: bool = True) -> Path:
    """A 4 x 3 m grid of 5 cm cells: two rooms split at y = 2 m, with or without a door."""
    occ = np.zeros((60, 80), np.float32)
    occ[[0, -1], :], occ[:, [0, -1]] = 1, 1
    occ[29:31, :] = 1
    if door:
        occ[29:31, 35:50] = 0
    path = tmp_path / ("door.npz" if door else "wall.npz")
    save_grid(Grid(occ, GridSpec((-1.0, 0.5), 0.05, occ.shape)), path)
    return path


def test_plan_writes_path_csv_and_images(tmp_path: Path) -> None:
    out, csv, png, pot = (tmp_path / n for n in ("p.json", "p.csv", "o.png", "u.png"))
    code, err = run(
        DOORWAY,
        "--start",
        "1,1",
        "--goal",
        "3,7",
        "-o",
        out,
        "--csv",
        csv,
        "--png",
        png,
        "--potential",
        pot,
    )
    assert code == 0, err
    assert "wrote" in err
    doc = json.loads(out.read_text())
    assert doc["found"] is True and doc["solver"] == "exact"
    assert doc["start"] == {"world_m": [1.0, 1.0], "cell": [30, 30]}
    assert doc["goal"] == {"world_m": [3.0, 7.0], "cell": [150, 70]}
    assert doc["parameters"]["robot_radius_m"] == 0.2
    assert doc["iterations"] >= 1 and doc["min_clearance_m"] >= 0.2
    assert doc["grid"]["shape"] == [200, 140] and len(doc["grid"]["sha256"]) == 64
    back = read_path_json(out)
    spec = load_grid(DOORWAY).spec
    x, y = spec.cell_to_world(back.cells[:, 0], back.cells[:, 1])
    # along the gradient: each waypoint in its cell, half a cell from the next
    assert np.abs(back.waypoints_m - np.c_[x, y]).max() <= 0.5 * spec.resolution_m + 1e-9
    assert np.hypot(*np.diff(back.waypoints_m, axis=0).T).max() <= 1.5 * spec.resolution_m
    np.testing.assert_allclose(back.waypoints_m[[0, -1]], np.c_[x, y][[0, -1]], atol=1e-9)
    assert doc["parameters"]["path"] == "gradient"
    assert doc["length_m"] > np.hypot(2.0, 6.0)
    np.testing.assert_allclose(read_path_csv(csv), back.waypoints_m, atol=1e-8)
    overlay, potential = cv2.imread(str(png)), cv2.imread(str(pot), cv2.IMREAD_UNCHANGED)
    assert overlay.shape == (200, 140, 3) and potential.shape == (200, 140)
    r, c = back.cells[0]
    assert overlay[199 - r, c].tolist() == [0, 200, 0]  # start green; top row = highest y
    r, c = back.cells[-1]
    assert potential[199 - r, c] == 255 and potential[0, 0] == 0  # goal brightest, walls black


def test_no_path_exits_3_and_records_found_false(tmp_path: Path) -> None:
    grid, out, csv = two_rooms(tmp_path, door=False), tmp_path / "p.json", tmp_path / "p.csv"
    code, err = run(grid, "--start", "0,1", "--goal", "0,2.5", "-o", out, "--csv", csv)
    assert code == EXIT_NO_PATH
    assert err.startswith("error: ") and "not connected" in err and err.count("\n") == 1
    doc = json.loads(out.read_text())
    assert doc["found"] is False and doc["waypoints"]["cells"] == []
    assert read_path_csv(csv).shape == (0, 2)
    code, _ = run(
        two_rooms(tmp_path), "--start", "0,1", "--goal", "0,2.5", "-o", tmp_path / "q.json"
    )
    assert code == 0


def test_start_in_an_obstacle_is_a_usage_error_and_writes_nothing(tmp_path: Path) -> None:
    out, grid = tmp_path / "p.json", two_rooms(tmp_path)
    code, err = run(grid, "--start", "0,2", "--goal", "0,2.5", "-o", out)
    assert code == EXIT_USAGE and "start cell [30, 20] is an obstacle" in err
    code, err = run(grid, "--start", "0,1", "--goal", "9,2.5", "-o", out)
    assert code == EXIT_USAGE and "goal (9, 2.5) m is cell [40, 200], outside the grid" in err
    assert not out.exists()


def test_cells_solver_and_safe_distance_options(tmp_path: Path) -> None:
    out = tmp_path / "p.json"
    code, err = run(
        two_rooms(tmp_path),
        "--start",
        "10,10",
        "--goal",
        "50,70",
        "--cells",
        "--solver",
        "fast",
        "--safe-distance",
        "0",
        "--robot-radius",
        "0.1",
        "-o",
        out,
    )
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert doc["start"]["cell"] == [10, 10] and doc["start"]["world_m"] == [-0.475, 1.025]
    assert doc["solver"] == "fast" and doc["parameters"]["safe_distance_m"] == 0.0


def test_outputs_are_not_replaced_without_overwrite(tmp_path: Path) -> None:
    out, png = tmp_path / "p.json", tmp_path / "o.png"
    args = (two_rooms(tmp_path), "--start", "0,1", "--goal", "0,2.5", "-o", out, "--png", png)
    assert run(*args)[0] == 0
    before = out.read_bytes()
    code, err = run(*args)
    assert code == EXIT_USAGE and "output exists" in err
    assert out.read_bytes() == before
    assert run(*args, "--overwrite")[0] == 0


@pytest.mark.parametrize("value", ["1", "a,b", "1,2,3"])
def test_bad_coordinates_are_usage_errors(tmp_path: Path, value: str) -> None:
    code, err = run(DOORWAY, "--start", value, "--goal", "3,7", "-o", tmp_path / "p.json")
    assert code == EXIT_USAGE and "two numbers" in err


def test_negative_coordinates_are_accepted(tmp_path: Path) -> None:
    code, err = run(
        two_rooms(tmp_path), "--start", "-0.5,1", "--goal", "-0.5,2.5", "-o", tmp_path / "p.json"
    )
    assert code == 0, err


def test_reading_junk_path_files_fails_cleanly(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"found": true}')
    with pytest.raises(PathFormatError):
        read_path_json(bad)
    bad.write_text("1,2\n")
    with pytest.raises(PathFormatError):
        read_path_csv(bad)


@pytest.mark.parametrize("solver", ["exact", "fast", "paper-gs"])
def test_a_grid_without_obstacles(tmp_path: Path, solver: str) -> None:
    """Nothing to keep clear of: a straight path, and min clearance null (no finite value)."""
    grid = tmp_path / "open.npz"
    save_grid(Grid(np.zeros((20, 20), np.float32), GridSpec((0.0, 0.0), 0.1, (20, 20))), grid)
    code, err = run(
        grid,
        "--start",
        "0.5,0.5",
        "--goal",
        "1.5,1.5",
        "--solver",
        solver,
        "-o",
        tmp_path / "p.json",
    )
    assert code == 0, err
    assert "unbounded (no obstacle in the grid)" in err
    doc = json.loads((tmp_path / "p.json").read_text())
    assert doc["found"] and doc["min_clearance_m"] is None
    assert doc["length_m"] == pytest.approx(10 * 0.1 * 2**0.5)


def test_plan_draws_progress_on_a_terminal_only(tmp_path: Path) -> None:
    """On a terminal ``plan`` shows a 'planning' bar while the potential is solved; not in a
    pipe or a file (the bar never reaches a log)."""
    import os
    import pty
    import subprocess
    import sys

    args = [sys.executable, "-m", "occfuse", "plan", str(DOORWAY), "--start", "3.0,3.0"]
    args += ["--goal", "3.0,7.2", "--overwrite"]
    env = {**os.environ, "PYTHONPATH": str(SAMPLES.parent), "COLUMNS": "80"}
    leader, follower = pty.openpty()
    try:
        done = subprocess.run(
            [*args, "-o", str(tmp_path / "a.json")],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=follower,
            env=env,
            timeout=120,
            check=False,
        )
        os.close(follower)
        shown = b""
        while True:
            try:
                chunk = os.read(leader, 1 << 16)
            except OSError:  # the terminal's other end is closed: all read
                break
            if not chunk:
                break
            shown += chunk
    finally:
        os.close(leader)
    assert done.returncode == 0, shown
    assert b"planning" in shown and b"path:" in shown
    piped = subprocess.run(
        [*args, "-o", str(tmp_path / "b.json")],
        capture_output=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert piped.returncode == 0, piped.stderr
    assert b"planning" not in piped.stderr and b"path:" in piped.stderr
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


def test_out_of_memory_while_solving_is_one_line_naming_the_grid(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from occfuse.core.planning import solvers

    def no_memory(*args: object, **kwargs: object) -> None:
        raise MemoryError()  # what SuperLU raises when its factors do not fit

    monkeypatch.setitem(solvers.SOLVERS, "exact", no_memory)
    grid = two_rooms(tmp_path)
    code, err = run(grid, "--start", "0.5,1", "--goal", "0.5,3", "-o", tmp_path / "p.json")
    assert code == 1, err
    assert err.splitlines() == [
        f"error: {grid}: out of memory planning on 60x80 cells with the exact solver "
        "(use --solver fast, or a coarser grid (build-grid --resolution))"
    ]
    assert not (tmp_path / "p.json").exists()


def test_without_potential_the_solve_stops_early_with_the_same_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from occfuse.core.planning import harmonic

    monkeypatch.setattr(harmonic, "_NEW_CELLS", 300)  # a small grid in many windows
    grid = two_rooms(tmp_path)
    docs = []
    for extra in ([], ["--potential", str(tmp_path / "u.png")]):
        out = tmp_path / f"p{len(extra)}.json"
        code, err = run(grid, "--start", "0.5,1.6", "--goal", "0.5,1.0", "-o", out, *extra)
        assert code == 0, err
        docs.append(json.loads(out.read_text()))
    partial, full = docs
    assert partial["waypoints"] == full["waypoints"]
    assert partial["iterations"] < full["iterations"]  # the start is in the goal's room
