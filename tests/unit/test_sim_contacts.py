"""Where the simulated robot touches a wall or an obstacle (occfuse.sim.contacts)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from occfuse.sim.contacts import contacts
from occfuse.sim.trajectory import Trajectory, drive
from occfuse.sim.world import Obstacle, Robot, Wall, World, load_world

WORLDS = Path(__file__).resolve().parents[2] / "configs" / "worlds"
BOX = ((2.0, 1.0), (3.0, 1.0), (3.0, 2.0), (2.0, 2.0))


def straight(y: float, x0: float = 0.0, x1: float = 5.0, n: int = 501) -> Trajectory:
    """Along y = ``y`` from ``x0`` to ``x1`` at 1 m/s, one pose per centimetre."""
    x = np.linspace(x0, x1, n)
    return Trajectory(x - x0, np.c_[x, np.full(n, y), np.zeros(n)])


def world(*, walls: tuple[Wall, ...] = (), obstacles: tuple[Obstacle, ...] = ()) -> World:
    return World(walls=walls, obstacles=obstacles, robot=Robot(start=(0.0, 0.0, 0.0)))


@pytest.mark.parametrize(
    ("y", "expected"),
    [(0.85, 0.15), (0.7, None), (1.5, 0.0), (2.19, 0.19), (2.21, None)],
)
def test_distance_to_a_box_within_the_radius(y: float, expected: float | None) -> None:
    found = contacts(world(obstacles=(Obstacle(BOX, name="box"),)), straight(y))
    if expected is None:
        assert found == []
        return
    (c,) = found
    assert c.what == "obstacle 'box'"
    assert c.distance_m == pytest.approx(expected, abs=1e-9)
    assert 2.0 <= c.x <= 3.0 and c.y == y  # the closest pose lies beside the box
    assert c.t_s == pytest.approx(c.x)


def test_a_corner_is_measured_diagonally() -> None:
    # passing below and left of the corner (2, 1): at y = 0.9 the nearest point is the corner
    # for x < 2, the bottom face for 2 <= x <= 3
    (c,) = contacts(world(obstacles=(Obstacle(BOX),)), straight(0.9, 0.0, 1.95))
    assert c.what == "obstacle 0"
    assert c.distance_m == pytest.approx(np.hypot(0.05, 0.1), abs=1e-9)


def test_walls_count_with_half_their_thickness() -> None:
    wall = Wall(((0.0, 2.0), (5.0, 2.0)), thickness=0.2)
    (c,) = contacts(world(walls=(wall,)), straight(1.75))  # 0.25 from the line, 0.15 from its face
    assert c.what == "wall 0" and c.distance_m == pytest.approx(0.15)
    assert contacts(world(walls=(wall,)), straight(1.65)) == []


def test_an_obstacle_counts_only_while_present() -> None:
    gone = Obstacle(BOX, present=(10.0, 20.0))  # the pass over it takes 5 s
    assert contacts(world(obstacles=(gone,)), straight(1.5)) == []
    there = Obstacle(BOX, present=(2.5, 20.0))  # appears while the robot is over it
    (c,) = contacts(world(obstacles=(there,)), straight(1.5))
    assert c.distance_m == 0.0 and c.t_s >= 2.5


def test_closest_first_and_one_per_shape() -> None:
    a = Obstacle(BOX, name="a")
    b = Obstacle(((4.0, 1.6), (4.5, 1.6), (4.5, 1.7)), name="b")  # 0.05 above the path at y 1.55
    found = contacts(world(obstacles=(b, a)), straight(1.55))
    assert [c.what for c in found] == ["obstacle 'a'", "obstacle 'b'"]
    assert found[0].distance_m == 0.0 and found[1].distance_m == pytest.approx(0.05)


def test_the_shipped_worlds_never_touch_anything() -> None:
    for path in sorted(WORLDS.glob("**/*.yaml")):
        if path.name == "README.md":
            continue
        w = load_world(path)
        if w.robot.waypoints:
            assert contacts(w, drive(w.robot)) == [], path
