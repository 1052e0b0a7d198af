"""``occfuse fuse`` on the sample logs: the paper's doorway result, the low boxes, provenance,
layers, outputs and errors. Each source grid is built once per module."""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from occfuse.cli.fuse import fuse
from occfuse.cli.main import _Group
from occfuse.core.grid import Grid, GridSpec, align_to
from occfuse.core.sensors.footprint import FootprintParams
from occfuse.errors import EXIT_DATA, EXIT_USAGE
from occfuse.io.grids import load_grid, save_grid
from occfuse.io.hashing import file_sha256
from occfuse.stages.build_config import BuildConfig
from occfuse.stages.build_grid import build_grid

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"
DOOR_X, DOOR_Y = (2.55, 3.45), (4.3, 4.7)  # the 1 m door of configs/worlds/office.yaml
ROBOT_DIAMETER = 0.4  # m (docs/EXPERIMENT.md)


@click.group(cls=_Group)
def app() -> None:
    """The command under occfuse's error boundary, as main.py will register it."""


app.add_command(fuse)


def run(*args: object) -> click.testing.Result:
    return CliRunner().invoke(app, ["fuse", *map(str, args)])


@pytest.fixture(scope="module")
def grids(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Source grids of the doorway and low-obstacle logs, as build-grid writes them."""
    out = tmp_path_factory.mktemp("grids")
    paths = {}
    for log, name, sensors, filt in [
        ("doorway", "sonar", ["sonar"], False),
        ("doorway", "sonar_f", ["sonar"], True),
        ("doorway", "laser", ["laser"], False),
        ("low_obstacles", "sonar_f", ["sonar"], True),
        ("low_obstacles", "laser", ["laser"], False),
    ]:
        path = out / f"{log}.{name}.npz"
        # the sensors' own evidence: without the robot's footprint, which frees the corridor
        # the robot drove through the door in every grid
        config = BuildConfig(footprint=FootprintParams(enabled=False))
        save_grid(build_grid(SAMPLES / f"{log}.mcap", sensors, config, filt).grid, path)
        paths[f"{log}.{name}"] = path
    return paths


def door_columns(grid: Grid) -> np.ndarray:
    """Per column of the door region: passable (every cell below 0.5)?"""
    x, _ = grid.spec.cell_to_world(0, np.arange(grid.spec.shape[1]))
    _, y = grid.spec.cell_to_world(np.arange(grid.spec.shape[0]), 0)
    cols = (x >= DOOR_X[0]) & (x <= DOOR_X[1])
    rows = (y >= DOOR_Y[0]) & (y <= DOOR_Y[1])
    return (grid.occupancy[np.ix_(rows, cols)] < 0.5).all(axis=0)


def widest_opening_m(grid: Grid) -> float:
    """The widest run of passable door columns, in metres."""
    best = run_ = 0
    for ok in door_columns(grid):
        run_ = run_ + 1 if ok else 0
        best = max(best, run_)
    return best * grid.spec.resolution_m


def low_box_cover(grid: Grid) -> list[float]:
    """Per low box of the office world: share of its footprint (+2 cells) held occupied."""
    world = yaml.safe_load((ROOT / "configs/worlds/office.yaml").read_text())
    boxes = [o for o in world["obstacles"] if o["name"].startswith("low_box")]
    assert len(boxes) == 2
    out = []
    for box in boxes:
        xs, ys = zip(*box["polygon"], strict=True)
        pad = 2 * grid.spec.resolution_m
        x, _ = grid.spec.cell_to_world(0, np.arange(grid.spec.shape[1]))
        _, y = grid.spec.cell_to_world(np.arange(grid.spec.shape[0]), 0)
        cols = (x >= min(xs) - pad) & (x <= max(xs) + pad)
        rows = (y >= min(ys) - pad) & (y <= max(ys) + pad)
        out.append(float((grid.occupancy[np.ix_(rows, cols)] > 0.65).mean()))
    return out


# --- the paper's results on the sample logs ----------------------------------------------------


@pytest.mark.slow
def test_two_grid_closes_the_doorway_and_filtration_opens_it(
    grids: dict[str, Path], tmp_path: Path
) -> None:
    closed, opened = tmp_path / "closed.npz", tmp_path / "open.npz"
    r = run(grids["doorway.sonar"], grids["doorway.laser"], "--method", "two-grid", "-o", closed)
    assert r.exit_code == 0, r.output
    r = run(
        grids["doorway.sonar_f"],
        grids["doorway.laser"],
        "--method",
        "two-grid-filtered",
        "-o",
        opened,
    )
    assert r.exit_code == 0, r.output
    assert not door_columns(load_grid(closed)).any()  # no column of the door passable
    assert widest_opening_m(load_grid(opened)) >= ROBOT_DIAMETER
    # the laser alone sees the door open: the sonar's wide beam is what closes it
    assert door_columns(load_grid(grids["doorway.laser"])).all()


@pytest.mark.parametrize(
    "method", ["two-grid-filtered", "two-grid-filtered-acc", "occfuse-evidence"]
)
@pytest.mark.slow
def test_filtered_methods_keep_the_low_boxes(
    grids: dict[str, Path], tmp_path: Path, method: str
) -> None:
    out = tmp_path / "fused.npz"
    r = run(
        grids["low_obstacles.sonar_f"], grids["low_obstacles.laser"], "--method", method, "-o", out
    )
    assert r.exit_code == 0, r.output
    assert min(low_box_cover(load_grid(out))) > 0.4
    assert max(low_box_cover(load_grid(grids["low_obstacles.laser"]))) < 0.05  # laser: blind


@pytest.mark.slow
def test_occfuse_evidence_opens_the_doorway(grids: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "fused.npz"
    r = run(
        grids["doorway.sonar_f"], grids["doorway.laser"], "--method", "occfuse-evidence", "-o", out
    )
    assert r.exit_code == 0, r.output
    assert widest_opening_m(load_grid(out)) >= ROBOT_DIAMETER


@pytest.mark.slow
def test_a_log_is_one_table_row(grids: dict[str, Path], tmp_path: Path) -> None:
    """From the log: the grids are built as build-grid builds them, then fused."""
    out = tmp_path / "row.npz"
    log = SAMPLES / "doorway.mcap"
    config = tmp_path / "c.yaml"
    config.write_text("footprint: {enabled: false}\n")  # as the fixture's grids
    r = run(
        log,
        "--sensors",
        "laser,sonar",
        "--method",
        "two-grid-filtered",
        "-o",
        out,
        "--layers",
        "-c",
        config,
    )
    assert r.exit_code == 0, r.output
    fused = load_grid(out)
    assert widest_opening_m(fused) >= ROBOT_DIAMETER
    meta = fused.meta
    assert meta["method"] == "two-grid-filtered" and meta["rule"] == "two-grid"
    assert meta["params"] == {"threshold": 0.75}
    assert meta["inputs"] == [{"path": str(log), "sha256": file_sha256(log)}]
    assert [s["name"] for s in meta["sources"]] == ["sonar-filtered", "laser"]
    assert meta["health"]["sonar-filtered"]["sonar"]["filter"]["removed"] > 0
    with np.load(out, allow_pickle=False) as data:
        assert list(data["layer_names"]) == ["sonar-filtered", "laser"]
        layers = data["layers"]
    for layer, name in zip(layers, ["doorway.sonar_f", "doorway.laser"], strict=True):
        np.testing.assert_array_equal(layer, load_grid(grids[name]).occupancy)


@pytest.mark.slow
def test_camera_and_sonar_one_grid_keeps_the_low_boxes(tmp_path: Path) -> None:
    """Table I's camera+sonar one grid: the camera sees the boxes the laser cannot."""
    out = tmp_path / "cs.npz"
    log, camera = SAMPLES / "low_obstacles.mcap", SAMPLES / "low_obstacles.truth.yaml"
    r = run(log, "--sensors", "camera,sonar", "--method", "one-grid", "--camera", camera, "-o", out)
    assert r.exit_code == 0, r.output
    fused = load_grid(out)
    assert min(low_box_cover(fused)) > 0.4
    assert fused.meta["sources"] == [
        {"name": "sonar+camera", "sensors": ["sonar", "camera"], "filter_sonar_with_laser": False}
    ]
    assert {"path": str(camera), "sha256": file_sha256(camera), "role": "camera"} in (
        fused.meta["inputs"]
    )


# --- provenance, outputs, config -------------------------------------------------------------


@pytest.mark.slow
def test_grid_form_provenance_and_outputs(grids: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "f.npz"
    a, b = grids["doorway.sonar_f"], grids["doorway.laser"]
    r = run(
        a,
        b,
        "--method",
        "two-grid-filtered-acc",
        "--acc",
        3,
        "--threshold",
        0.7,
        "-o",
        out,
        "--png",
        tmp_path / "f.png",
        "--map-yaml",
        tmp_path / "m.yaml",
        "--json",
    )
    assert r.exit_code == 0, r.output
    shown = json.loads(r.stdout)
    meta = load_grid(out).meta
    assert shown["params"] == meta["params"] == {"threshold": 0.7, "acc": 3}
    assert meta["stage"] == "fuse" and meta["method"] == "two-grid-filtered-acc"
    assert [i["sha256"] for i in meta["inputs"]] == [file_sha256(a), file_sha256(b)]
    assert meta["inputs"][0]["sensors"] == ["sonar"]
    for name in ("f.png", "f.yaml", "m.yaml", "m.pgm"):
        assert (tmp_path / name).is_file()
    with np.load(out, allow_pickle=False) as data:
        assert "layers" not in data.files


@pytest.mark.slow
def test_config_fusion_section_and_overrides(grids: dict[str, Path], tmp_path: Path) -> None:
    cfg = tmp_path / "fuse.yaml"
    cfg.write_text("fusion:\n  method: two-grid-acc\n  threshold: 0.7\n  acc: 1\n")
    a, b = grids["doorway.sonar"], grids["doorway.laser"]
    r = run(a, b, "-c", cfg, "-o", tmp_path / "a.npz")
    assert r.exit_code == 0, r.output
    assert load_grid(tmp_path / "a.npz").meta["params"] == {"threshold": 0.7, "acc": 1}
    r = run(a, b, "-c", cfg, "--threshold", 0.8, "--method", "two-grid", "-o", tmp_path / "b.npz")
    assert r.exit_code == 0, r.output
    assert load_grid(tmp_path / "b.npz").meta["params"] == {"threshold": 0.8}
    cfg.write_text("fusion:\n  treshold: 0.7\n")
    r = run(a, b, "-c", cfg, "--method", "two-grid", "-o", tmp_path / "c.npz")
    assert r.exit_code == EXIT_USAGE and "fusion.treshold" in r.stderr


@pytest.mark.slow
def test_grids_padded_to_their_union(grids: dict[str, Path], tmp_path: Path) -> None:
    laser = load_grid(grids["doorway.laser"])
    (ox, oy), res = laser.spec.origin_m, laser.spec.resolution_m
    rows, cols = laser.spec.shape
    crop = GridSpec((ox + 10 * res, oy + 20 * res), res, (rows - 40, cols - 30))
    save_grid(align_to(load_grid(grids["doorway.sonar_f"]), crop), tmp_path / "crop.npz")
    r = run(
        tmp_path / "crop.npz",
        grids["doorway.laser"],
        "--method",
        "two-grid-filtered",
        "-o",
        tmp_path / "f.npz",
    )
    assert r.exit_code == 0, r.output
    assert load_grid(tmp_path / "f.npz").spec == laser.spec


# --- errors -------------------------------------------------------------------------------------


@pytest.mark.slow
def test_misaligned_grids_name_both_specs(grids: dict[str, Path], tmp_path: Path) -> None:
    laser = load_grid(grids["doorway.laser"])
    (ox, oy), res = laser.spec.origin_m, laser.spec.resolution_m
    shifted = Grid(laser.occupancy, GridSpec((ox + res / 2, oy), res, laser.spec.shape))
    save_grid(shifted, tmp_path / "shifted.npz")
    r = run(
        grids["doorway.sonar"],
        tmp_path / "shifted.npz",
        "--method",
        "two-grid",
        "-o",
        tmp_path / "f.npz",
    )
    assert r.exit_code == EXIT_DATA
    assert str(shifted.spec) in r.stderr and str(laser.spec) in r.stderr
    assert "common spec" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "f.npz").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["{sonar}", "{laser}", "--method", "one-grid"], "from a log"),
        (["{sonar}", "{laser}", "--method", "two-grid-filtered"], "filter-sonar-with-laser"),
        (["{sonar}", "--method", "two-grid"], "at least two grids"),
        (["{sonar}", "{laser}", "--method", "two-grid", "--sensors", "sonar,laser"], "--sensors"),
        (["{sonar}", "{laser}"], "no fusion method"),
        (["{log}", "--method", "two-grid"], "--sensors"),
        (["{log}", "--sensors", "camera,sonar", "--method", "one-grid"], "needs --camera"),
        (["{sonar}", "{laser}", "--method", "two-grid", "--camera", "{log}"], "are for a LOG"),
        (["{log}", "--sensors", "camera,sonar", "--method", "two-grid-filtered"], "needs both"),
        (["{log}", "--sensors", "sonar", "--method", "two-grid"], "at least two sensors"),
        (["{log}", "{laser}", "--method", "two-grid"], "on its own"),
    ],
)
def test_usage_errors(
    grids: dict[str, Path], tmp_path: Path, args: list[str], message: str
) -> None:
    names = {
        "sonar": grids["doorway.sonar"],
        "laser": grids["doorway.laser"],
        "log": SAMPLES / "doorway.mcap",
    }
    r = run(*[a.format(**names) for a in args], "-o", tmp_path / "f.npz")
    assert r.exit_code == EXIT_USAGE, r.output
    assert message in r.stderr
    assert not (tmp_path / "f.npz").exists()


@pytest.mark.slow
def test_outputs_are_not_replaced_without_overwrite(grids: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "f.npz"
    args = [grids["doorway.sonar"], grids["doorway.laser"], "--method", "two-grid", "-o", out]
    assert run(*args).exit_code == 0
    r = run(*args)
    assert r.exit_code == EXIT_USAGE and "--overwrite" in r.stderr
    assert run(*args, "--overwrite").exit_code == 0
    r = run(*args[:-1], tmp_path / "f.png", "--layers")
    assert r.exit_code == EXIT_USAGE and "--layers needs an .npz" in r.stderr


def test_help_says_grid1_is_the_less_accurate() -> None:
    r = CliRunner().invoke(fuse, ["--help"])
    assert r.exit_code == 0
    assert "GRID1 is the LEAST accurate" in r.output
    for name in ("two-grid-filtered-acc", "occfuse-evidence", "--layers", "--acc"):
        assert name in r.output


@pytest.mark.slow
def test_the_same_grid_twice_keeps_two_layers(grids: dict[str, Path], tmp_path: Path) -> None:
    out, laser = tmp_path / "f.npz", grids["doorway.laser"]
    r = run(laser, laser, "--method", "two-grid", "-o", out, "--layers")
    assert r.exit_code == 0, r.output
    with np.load(out, allow_pickle=False) as data:
        assert list(data["layer_names"]) == [str(laser), f"{laser}#2"]


def test_a_log_without_its_suffix_is_fused_as_a_log(tmp_path: Path) -> None:
    """A recorder's ``run.bag.active`` (or any log without a suffix) is known by its bytes."""
    from occfuse.stages.fuse import is_log

    log = tmp_path / "doorway.mcap.active"
    log.write_bytes((SAMPLES / "doorway.mcap").read_bytes())
    assert is_log(log) and is_log(SAMPLES / "doorway.mcap")
    grid = tmp_path / "g.npz"
    grid.write_bytes(b"PK\x03\x04not a log")
    assert not is_log(grid) and not is_log(tmp_path / "missing")
