"""``-`` as standard input and output: grids and paths through shell pipelines."""

from __future__ import annotations

import hashlib
import io
import json
import os
import pty
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.core.grid import Grid, GridSpec
from occfuse.io.grids import load_grid, load_npz_bytes, save_grid

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"


def occfuse(*args: str | Path, stdin: bytes | None = None) -> subprocess.CompletedProcess[bytes]:
    """``python -m occfuse ARGS`` with ``stdin`` piped in; stdout and stderr captured."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    return subprocess.run(
        [sys.executable, "-m", "occfuse", *map(str, args)],
        input=stdin if stdin is not None else b"",
        capture_output=True,
        env=env,
        timeout=300,
        check=False,
    )


def invoke(*args: str | Path, stdin: bytes | None = None) -> tuple[int, bytes, str]:
    result = CliRunner().invoke(cli, [str(a) for a in args], input=stdin)
    return result.exit_code, result.stdout_bytes, result.stderr


def room(tmp_path: Path, name: str = "room.npz", p_wall: float = 1.0) -> Path:
    """A 3 x 2 m room of 5 cm cells, walls all round."""
    occ = np.zeros((40, 60), np.float32)
    occ[[0, -1], :], occ[:, [0, -1]] = p_wall, p_wall
    path = tmp_path / name
    save_grid(Grid(occ, GridSpec((0.0, 0.0), 0.05, occ.shape), meta={"sensors": ["laser"]}), path)
    return path


PLAN = ("--start", "0.5,0.5", "--goal", "2.5,1.5", "--robot-radius", "0.1")


@pytest.mark.slow
def test_build_grid_plan_evaluate_as_one_pipeline(tmp_path: Path) -> None:
    log, pattern = SAMPLES / "doorway.mcap", SAMPLES / "doorway.pattern.npz"
    built = occfuse("build-grid", log, "--sensor", "laser", "-o", "-")
    assert built.returncode == 0, built.stderr
    assert b"wrote standard output" in built.stderr
    grid = load_npz_bytes(built.stdout)
    planned = occfuse("plan", "-", "--start", "1,1", "--goal", "3,7", "-o", "-", stdin=built.stdout)
    assert planned.returncode == 0, planned.stderr
    doc = json.loads(planned.stdout)  # stdout holds the path JSON and nothing else
    assert doc["found"] is True and doc["grid"]["path"] == "-"
    assert doc["grid"]["sha256"] == hashlib.sha256(built.stdout).hexdigest()
    assert doc["grid"]["shape"] == list(grid.spec.shape)
    assert b"path:" in planned.stderr and b"wrote standard output" in planned.stderr
    scored = occfuse("evaluate", "-", "--pattern", pattern, "--json", stdin=planned.stdout)
    assert scored.returncode == 0, scored.stderr
    metrics = json.loads(scored.stdout)
    assert metrics["path"] == "-" and metrics["safety"]["found"] is True
    assert not list(tmp_path.iterdir())  # nothing but the pipe


def test_plan_reads_a_grid_from_stdin_and_writes_the_path_file(tmp_path: Path) -> None:
    grid = room(tmp_path).read_bytes()
    code, out, err = invoke("plan", "-", *PLAN, "-o", tmp_path / "p.json", stdin=grid)
    assert code == 0, err
    assert out == b""
    doc = json.loads((tmp_path / "p.json").read_text())
    assert doc["found"] and doc["grid"]["sha256"] == hashlib.sha256(grid).hexdigest()


def test_plan_to_stdout_equals_plan_to_a_file(tmp_path: Path) -> None:
    grid = room(tmp_path)
    code, out, err = invoke("plan", grid, *PLAN, "-o", "-")
    assert code == 0, err
    assert "wrote standard output" in err
    code, _, err = invoke("plan", grid, *PLAN, "-o", tmp_path / "p.json")
    assert code == 0, err
    assert out == (tmp_path / "p.json").read_bytes()


def test_fuse_reads_one_grid_from_stdin(tmp_path: Path) -> None:
    a, b = room(tmp_path, "a.npz", 0.9), room(tmp_path, "b.npz", 0.7)
    args = ("--method", "two-grid")
    code, out, err = invoke("fuse", a, "-", *args, "-o", "-", stdin=b.read_bytes())
    assert code == 0, err
    code, _, err = invoke("fuse", a, b, *args, "-o", tmp_path / "f.npz")
    assert code == 0, err
    piped, filed = load_npz_bytes(out), load_grid(tmp_path / "f.npz")
    np.testing.assert_array_equal(piped.occupancy, filed.occupancy)
    assert piped.meta["inputs"][1]["path"] == "-"
    assert piped.meta["inputs"][1]["sha256"] == filed.meta["inputs"][1]["sha256"]
    np.load(io.BytesIO(out), allow_pickle=False)  # a plain .npz


def test_evaluate_reads_the_path_from_stdin(tmp_path: Path) -> None:
    grid = room(tmp_path)
    code, path_json, err = invoke("plan", grid, *PLAN, "-o", "-")
    assert code == 0, err
    code, out, err = invoke("evaluate", "-", "--pattern", grid, "--json", stdin=path_json)
    assert code == 0, err
    assert json.loads(out)["safety"]["found"] is True


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ("fuse", "-", "-", "--method", "two-grid", "-o", "x.npz"),
            "standard input (-) named twice",
        ),
        (("evaluate", "-", "--pattern", "-"), "standard input (-) named twice"),
        (("plan", "g.npz", *PLAN, "-o", "p.json", "--png", "-"), "--png - is not allowed"),
        (("plan", "g.npz", *PLAN, "-o", "-", "--csv", "-"), "--csv - is not allowed"),
        (("build-grid", "l.mcap", "--sensor", "laser", "-o", "g.npz", "--png", "-"), "--png -"),
        (("fuse", "a.npz", "b.npz", "-o", "-", "--map-yaml", "-"), "--map-yaml - is not"),
        (("build-grid", "l.mcap", "--sensor", "laser", "-o", "-", "--json"), "--json and -o -"),
        (("build-grid", "-", "--sensor", "laser", "-o", "g.npz"), "a log cannot be read from"),
        (("evaluate", "p.json", "--pattern", "g.npz", "-o", "-"), "-o - is not allowed"),
    ],
)
def test_stdio_usage_errors_are_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: tuple[str, ...], message: str
) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = invoke(*args, stdin=b"")
    assert code == 2, err
    assert message in err and len(err.strip().splitlines()) == 1 and err.startswith("error: ")
    assert out == b""


def test_a_failing_command_writes_nothing_to_stdout(tmp_path: Path) -> None:
    grid = room(tmp_path)
    code, out, err = invoke("plan", grid, "--start", "9,9", "--goal", "1,1", "-o", "-")
    assert code == 2 and out == b"" and "outside" in err
    code, out, err = invoke("plan", "-", *PLAN, "-o", "-", stdin=b"not a grid")
    assert code == 1 and out == b"" and "zip signature" in err
    code, out, err = invoke("fuse", grid, "-", "--method", "two-grid", "-o", "-", stdin=b"")
    assert code == 1 and out == b"" and "standard input is empty" in err


def test_no_path_still_writes_the_document_to_stdout(tmp_path: Path) -> None:
    occ = np.zeros((40, 60), np.float32)
    occ[:, 29:31] = 1.0  # a wall between start and goal
    save_grid(Grid(occ, GridSpec((0.0, 0.0), 0.05, occ.shape)), tmp_path / "w.npz")
    code, out, err = invoke("plan", tmp_path / "w.npz", *PLAN, "-o", "-")
    assert code == 3, err
    assert json.loads(out)["found"] is False and "path on standard output" in err


def test_binary_npz_is_not_written_to_a_terminal(tmp_path: Path) -> None:
    a, b = room(tmp_path, "a.npz"), room(tmp_path, "b.npz")
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    leader, follower = pty.openpty()
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "occfuse", "fuse", a, b, "--method", "two-grid", "-o", "-"],
            stdout=follower,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            env=env,
            timeout=120,
            check=False,
        )
        os.set_blocking(leader, False)
        try:
            shown = os.read(leader, 65536)
        except BlockingIOError:
            shown = b""
    finally:
        os.close(leader)
        os.close(follower)
    err = proc.stderr.decode()
    assert proc.returncode == 2, err
    assert "will not write a grid .npz to a terminal" in err and len(err.splitlines()) == 1
    assert b"PK" not in shown
