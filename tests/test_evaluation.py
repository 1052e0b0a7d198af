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
