"""The simulator's world files, motion and ground truth."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from occfuse.errors import ConfigError
from occfuse.sim.simulate import pattern_grid
from occfuse.sim.trajectory import DT, drive
from occfuse.sim.world import Robot, faces, load_world

WORLDS = Path(__file__).resolve().parents[2] / "configs" / "worlds"


def test_situations_extend_the_office() -> None:
    base = load_world(WORLDS / "office.yaml")
    for name in ("normal", "doorway", "low_obstacles"):
        w = load_world(WORLDS / f"{name}.yaml")
        assert w.name == name
        assert w.walls == base.walls and w.obstacles == base.obstacles
        assert w.robot.waypoints and w.robot.radius == 0.2


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "robot: {start: [1, 1, 0], sped: 1}\nwalls: [{points: [[0, 0], [1, 0]]}]",
            r"unknown key robot\.sped",
        ),
        ("robot: {start: [1, 1, 0]}\nwalls: [{points: [[0, 0]]}]", "at least two points"),
        (
            "robot: {start: [1, 1, 0]}\nwalls: [{points: [[0, 0], [1, 0]], surface: shiny}]",
            r"walls\[0\]\.surface: 'shiny' is not one of",
        ),
        (
            "robot: {start: [1, 1, 0]}\nwalls: [{points: [[0, 0], [1, 0]]}]\n"
            "faults: [{sensor: laser, kind: overexposed, start: 0, end: 1}]",
            "does not apply",
        ),
        ("robot: {start: [50, 1, 0]}\nwalls: [{points: [[0, 0], [1, 0]]}]", "outside the world"),
        ("robot: {start: [1, 1, 0]}", "at least one wall"),
    ],
)
def test_bad_worlds_name_the_problem(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "w.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as info:
        load_world(path)
    assert str(path) in str(info.value)


def test_extends_cycle_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "a.yaml").write_text("extends: b.yaml\n")
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")
    with pytest.raises(ConfigError, match="includes itself"):
        load_world(tmp_path / "a.yaml")


def test_pattern_grid_has_walls_door_and_boxes() -> None:
    w = load_world(WORLDS / "office.yaml")
    g = pattern_grid(w)
    assert g.spec.resolution_m == 0.05
    occ = g.occupancy > 0.5

    def at(x: float, y: float) -> bool:
        r, c = g.spec.world_to_cell(np.array([x]), np.array([y]))
        return bool(occ[r[0], c[0]])

    assert at(3.0, 0.0) and at(6.0, 4.0) and at(1.0, 4.5) and at(5.0, 4.5)  # walls
    assert not at(3.0, 4.5) and not at(2.6, 4.5) and not at(3.4, 4.5)  # the 1 m door
    assert at(1.75, 2.0) and at(4.0, 1.6)  # the low boxes
    assert not at(3.0, 2.0) and not at(3.0, 7.0)  # free floor
    # the door is 1.0 m = 20 cells wide along the dividing wall's row
    r, _ = g.spec.world_to_cell(np.array([0.0]), np.array([4.5]))
    _, c0 = g.spec.world_to_cell(np.array([0.2]), np.array([0.0]))
    _, c1 = g.spec.world_to_cell(np.array([5.8]), np.array([0.0]))
    assert (~occ[r[0], c0[0] : c1[0] + 1]).sum() == 20


def test_trajectory_respects_speed_and_turn_rate() -> None:
    robot = Robot(
        start=(0.0, 0.0, 0.0),
        waypoints=((2.0, 0.0), (2.0, 2.0), (0.0, 0.0)),
        speed=0.4,
        max_turn_rate=0.7,
        stops=(1.0,),
    )
    tr = drive(robot)
    step = np.hypot(*np.diff(tr.pose[:, :2], axis=0).T) / DT
    turn = np.abs(np.diff(np.unwrap(tr.pose[:, 2]))) / DT
    assert step.max() <= 0.4 + 1e-9
    assert turn.max() <= 0.7 + 1e-9
    for wx, wy in robot.waypoints:
        assert np.hypot(tr.pose[:, 0] - wx, tr.pose[:, 1] - wy).min() <= 0.05 + 1e-9
    # heading follows the direction of motion (a unicycle never slides sideways)
    d = np.diff(tr.pose[:, :2], axis=0)
    moving = np.hypot(*d.T) > 1e-6
    lateral = -np.sin(tr.pose[1:, 2]) * d[:, 0] + np.cos(tr.pose[1:, 2]) * d[:, 1]
    assert np.abs(lateral[moving]).max() < 1e-9
    assert tr.duration > 2 + 2 + math.hypot(2, 2)  # at most 1 m/s average... and it stopped


@pytest.mark.parametrize("name", ["normal", "doorway", "low_obstacles"])
def test_sample_trajectories_keep_clear_of_obstacles(name: str) -> None:
    from scipy import ndimage

    w = load_world(WORLDS / f"{name}.yaml")
    g = pattern_grid(w)
    dist = ndimage.distance_transform_edt(g.occupancy < 0.5) * g.spec.resolution_m
    tr = drive(w.robot)
    r, c = g.spec.world_to_cell(tr.pose[:, 0], tr.pose[:, 1])
    assert dist[r, c].min() >= w.robot.radius + 0.05


def test_faces_flatten_walls_and_obstacles() -> None:
    w = load_world(WORLDS / "office.yaml")
    f = faces(w)
    assert f.seg.shape == (4 + 1 + 1 + 4 * 4, 4)
    assert set(np.unique(f.surface)) == {0, 1}
    assert (f.height[f.owner >= 3] <= 1.2).all()
