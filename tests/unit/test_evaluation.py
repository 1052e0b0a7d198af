"""Grid-quality metrics on hand-made grids with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from occfuse.core.evaluation import grid_quality


def pattern() -> np.ndarray:
    p = np.zeros((10, 10), np.float32)
    p[:, 5] = 1.0  # a wall down column 5
    return p


def test_perfect_grid() -> None:
    q = grid_quality(pattern(), pattern(), tol=0)
    assert (q.tp, q.fp, q.fn) == (10, 0, 0)
    assert q.f1 == 1.0 and q.iou == 1.0 and q.kappa == pytest.approx(1.0)
    assert q.coverage == 1.0 and q.free_agreement == 1.0 and q.obstacles_called_free == 0.0


def test_tolerance_accepts_a_one_cell_shift() -> None:
    g = np.zeros((10, 10), np.float32)
    g[:, 6] = 1.0
    assert grid_quality(g, pattern(), tol=0).f1 == 0.0
    q = grid_quality(g, pattern(), tol=1)
    assert q.f1 == 1.0 and (q.tp, q.fp, q.fn) == (10, 0, 0)


def test_hand_counted_confusion() -> None:
    g = np.full((10, 10), 0.5, np.float32)  # unknown everywhere ...
    g[:, :5] = 0.0  # ... but the left half seen free
    g[0:4, 5] = 1.0  # 4 wall cells found
    g[2, 1] = 1.0  # one false obstacle
    g[8, 5] = 0.0  # one wall cell called free
    q = grid_quality(g, pattern(), tol=0)
    assert q.tp == 4 and q.fp == 1
    # visible pattern obstacles: within 1 cell of a known cell: all 10 rows of column 5
    assert q.fn == 6
    assert q.precision == pytest.approx(4 / 5) and q.recall == pytest.approx(4 / 10)
    assert q.f1 == pytest.approx(2 * 0.8 * 0.4 / 1.2)
    assert q.iou == pytest.approx(4 / 11)
    assert q.coverage == pytest.approx((50 + 4 + 1) / 100)
    assert q.obstacles_called_free == pytest.approx(1 / 10)
    assert q.free_agreement == pytest.approx(49 / 50)


def test_cross_entropy_is_clamped_and_nothing_known_is_nan() -> None:
    g = 1.0 - pattern()  # everything wrong and certain
    q = grid_quality(g, pattern(), tol=0)
    assert q.cross_entropy == pytest.approx(-math.log(1e-3))
    blank = grid_quality(np.full((10, 10), 0.5, np.float32), pattern())
    assert math.isnan(blank.precision) and blank.coverage == 0.0


def test_path_safety_on_a_corridor() -> None:
    from occfuse.core.evaluation import Clearance, path_safety

    occ = np.zeros((20, 40), bool)
    occ[0, :] = occ[-1, :] = True  # walls at rows 0 and 19 of a 5 cm grid
    clear = Clearance(occ, (0.0, 0.0), 0.05)
    # along the middle (row 9.5 -> y = 0.475 m): 9 and 10 cells from the walls
    path = np.array([[0.3, 0.475], [1.5, 0.475]])
    s = path_safety(path, clear, robot_radius=0.2, cell_size=0.05)
    assert s.found and s.min_cells == pytest.approx(9.0) and s.min_m == pytest.approx(0.45)
    assert s.length_m == pytest.approx(1.2) and not s.collision
    # a path that cuts through the wall has safety 0 and collides
    bad = np.array([[0.3, 0.475], [0.3, 0.0], [1.0, 0.0]])
    s = path_safety(bad, clear, robot_radius=0.2)
    assert s.min_m == 0.0 and s.collision and s.below_diameter
    # in 10 cm cells the same clearance is half as many cells
    s = path_safety(path, clear, robot_radius=0.2, cell_size=0.1)
    assert s.min_cells == pytest.approx(4.5)


def test_path_safety_samples_between_waypoints() -> None:
    from occfuse.core.evaluation import Clearance, path_safety
    from occfuse.core.polyline import densify

    occ = np.zeros((20, 20), bool)
    occ[:, 10] = True  # a one-cell wall at x = 0.5..0.55
    clear = Clearance(occ, (0.0, 0.0), 0.05)
    hop = np.array([[0.2, 0.5], [0.9, 0.5]])  # two waypoints either side of the wall
    s = path_safety(hop, clear, robot_radius=0.2)
    assert s.min_m == 0.0
    pts = densify(hop, 0.025)
    assert np.hypot(*np.diff(pts, axis=0).T).max() <= 0.025 + 1e-12


def test_resample_nearest_onto_a_finer_pattern() -> None:
    from occfuse.core.grid import Grid, GridSpec, resample_nearest

    coarse = Grid(np.array([[0.0, 1.0]], np.float32), GridSpec((0.0, 0.0), 0.1, (1, 2)))
    fine = resample_nearest(coarse, GridSpec((0.0, -0.05), 0.05, (3, 5)))
    # rows at y -0.025 (outside), 0.025 and 0.075; cols at x 0.025 .. 0.225 (the last outside)
    assert fine.occupancy.tolist() == [[0.5] * 5, [0, 0, 1, 1, 0.5], [0, 0, 1, 1, 0.5]]


def test_path_safety_does_not_depend_on_rounding_or_on_where_the_scene_lies() -> None:
    """Waypoints on the centres of 10 cm cells lie on the borders of a 5 cm pattern's cells:
    ``(0.95 + 0.5) / 0.05`` is 28.999999999999996, which a bare floor put in cell 28; and a
    0.1 m segment came out 2 or 3 half-cell samples by rounding. Moving the path and the
    pattern together by whole cells must not change a number."""
    from occfuse.core.evaluation import Clearance, path_safety

    occ = np.zeros((60, 80), bool)
    occ[:, 60] = True  # a wall at column 60 of a 5 cm pattern (x 3.0 .. 3.05)
    straight = np.array([[0.05 + 0.1 * k, 0.05] for k in range(25)])  # x 0.05 .. 2.45
    zigzag = np.array([[0.05 + 0.1 * k, 0.05 + 0.1 * (k % 3)] for k in range(25)])
    for path in (straight, zigzag):
        results = set()
        for shift in [(0.0, 0.0), (-0.5, -0.5), (10.0, 20.0), (-3.3, 7.7), (123.45, -67.85)]:
            clear = Clearance(occ, shift, 0.05)
            s = path_safety(path + np.array(shift), clear, 0.2, cell_size=0.05)
            results.add((round(s.min_m, 9), round(s.avg_m, 9), s.samples))
        assert len(results) == 1, results
    s = path_safety(straight, Clearance(occ, (0.0, 0.0), 0.05), 0.2, cell_size=0.05)
    assert s.samples == 4 * 24 + 1  # every half pattern cell on each 0.1 m segment, and the end
    # the end (2.45, 0.05) is measured where it is: to the wall's cell centres at x 3.025,
    # y 0.025 and 0.075
    assert s.min_m == pytest.approx(np.hypot(0.575, 0.025))


def test_path_safety_is_the_same_either_side_of_an_obstacle() -> None:
    """A door 2.5 .. 3.5 m wide of 5 cm jambs, passed on the centres of 10 cm cells at x 2.95 or
    3.05, each 0.45 m from one jamb's face: the same safety, either way round. Snapping the
    samples to the centre of the pattern cell they fell in scored 0.50 m and 0.45 m."""
    from occfuse.core.evaluation import Clearance, path_safety

    occ = np.zeros((80, 120), bool)
    occ[40, :50] = occ[40, 70:] = True  # a wall at y 2.0 .. 2.05, door x 2.5 .. 3.5
    clear = Clearance(occ, (0.0, 0.0), 0.05)
    scores = set()
    for x in (2.95, 3.05):
        s = path_safety(np.array([[x, 0.55], [x, 3.55]]), clear, 0.2)
        scores.add(round(s.min_m, 9))
        assert s.min_m == pytest.approx(np.hypot(0.475, 0.0))  # to the jamb's nearer centre
    # and mirrored: the path and the door's mirror image about x = 3.0
    mirror = Clearance(occ[:, ::-1], (0.0, 0.0), 0.05)
    for x in (2.95, 3.05):
        scores.add(
            round(path_safety(np.array([[6.0 - x, 0.55], [6.0 - x, 3.55]]), mirror, 0.2).min_m, 9)
        )
    assert scores == {0.475}


def test_clearance_of_points_in_obstacles_outside_and_without_any() -> None:
    from occfuse.core.evaluation import Clearance

    occ = np.zeros((10, 10), bool)
    occ[4:7, 4:7] = True  # a 3 x 3 block: its centre is not on the rim, its rim is
    c = Clearance(occ, (1.0, 2.0), 0.1)
    pts = np.array(
        [[1.55, 2.55], [1.45, 2.55], [1.0, 2.0], [0.99, 2.5], [1.35, 2.55], [1.39, 2.39]]
    )
    got = c.at(pts)
    # in the block; a border of it (cell_floor: counts in the block's column 4); the grid's
    # corner (in cell 0, 0); outside; 0.1 left of the rim's centre (1.45, 2.55); off a corner
    assert got[:3].tolist() == [0.0, 0.0, pytest.approx(np.hypot(0.45, 0.45))]
    assert got[3] == 0.0 and got[4] == pytest.approx(0.1)
    assert got[5] == pytest.approx(np.hypot(0.06, 0.06))
    empty = Clearance(np.zeros((3, 3), bool), (0.0, 0.0), 0.1)
    assert empty.at(np.array([[0.1, 0.1], [1.0, 1.0]])).tolist() == [np.inf, 0.0]


def test_densify_takes_whole_steps_as_whole() -> None:
    from occfuse.core.polyline import densify

    for origin in (0.0, 0.3, 1e3 + 0.1):
        pts = densify(np.array([[origin, 0.0], [origin + 0.1, 0.0]]), 0.05)
        assert len(pts) == 3, origin  # 0.1 / 0.05 is 2 steps, not 3 by rounding
