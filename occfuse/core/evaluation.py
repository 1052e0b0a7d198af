"""Grid quality against a pattern (ground-truth) grid, beyond the paper's path safety.

All functions take probability arrays on the same cells. A cell is *occupied* above
``occupied`` (0.65), *free* below ``free`` (0.35), *unknown* in between; the pattern grid holds
only occupied and free cells (anything else counts as free there).

Occupied-cell matching allows a tolerance of ``tol`` cells (Euclidean): a grid obstacle within
``tol`` of a pattern obstacle is a true positive, and a pattern obstacle with a grid obstacle
within ``tol`` is recalled. Recall counts only the pattern obstacles the grid could have seen
(``observed_only``): those within ``tol + 1`` cells of a cell the grid knows (the far faces of
walls and rooms the sensors never looked into are not misses).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from occfuse.core.grid import cell_floor
from occfuse.core.polyline import densify

OCCUPIED = 0.65
FREE = 0.35
_FOUR_CONN = ndimage.generate_binary_structure(2, 1)


@dataclass(frozen=True)
class GridQuality:
    """Agreement of a grid with a pattern grid (see the module docstring for definitions)."""

    tp: int  # grid occupied, pattern occupied (within tol)
    fp: int  # grid occupied, no pattern obstacle within tol
    fn: int  # visible pattern obstacle with no grid obstacle within tol
    precision: float
    recall: float
    f1: float
    iou: float
    kappa: float  # Cohen's kappa over known cells, occupied vs free, no tolerance
    coverage: float  # share of the pattern's cells the grid knows
    free_agreement: float  # share of observed pattern-free cells the grid calls free
    obstacles_called_free: float  # share of pattern obstacles the grid calls free
    cross_entropy: float  # mean -log p(pattern class) over known cells, p clamped to [1e-3, 1)
    tolerance: int

    def as_dict(self) -> dict[str, float | int]:
        """Plain data."""
        return asdict(self)


def _within(mask: np.ndarray, tol: int) -> np.ndarray:
    """Cells within ``tol`` cells (Euclidean) of a True cell of ``mask``."""
    if not mask.any():
        return np.zeros_like(mask)
    return ndimage.distance_transform_edt(~mask) <= tol + 1e-9


def grid_quality(
    grid: np.ndarray,
    pattern: np.ndarray,
    tol: int = 1,
    observed_only: bool = True,
    occupied: float = OCCUPIED,
    free: float = FREE,
) -> GridQuality:
    """Compare ``grid`` with ``pattern`` (same shape, probabilities)."""
    if grid.shape != pattern.shape:
        raise ValueError(f"grid {grid.shape} and pattern {pattern.shape} differ in shape")
    g_occ, g_free = grid > occupied, grid < free
    known = g_occ | g_free
    p_occ = pattern > 0.5
    near_p = _within(p_occ, tol)
    near_g = _within(g_occ, tol)
    tp = int((g_occ & near_p).sum())
    fp = int((g_occ & ~near_p).sum())
    visible = p_occ & _within(known, tol + 1) if observed_only else p_occ
    recalled = int((visible & near_g).sum())
    fn = int(visible.sum()) - recalled
    precision = tp / (tp + fp) if tp + fp else math.nan
    recall = recalled / (recalled + fn) if recalled + fn else math.nan
    if math.isnan(precision) or math.isnan(recall):
        f1 = math.nan
    else:
        f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    iou = tp / (tp + fp + fn) if tp + fp + fn else math.nan
    free_seen = ~p_occ & known
    free_ok = float((g_free & free_seen).sum() / free_seen.sum()) if free_seen.any() else math.nan
    called_free = float((g_free & p_occ).sum() / p_occ.sum()) if p_occ.any() else math.nan
    p = np.clip(np.where(p_occ, grid, 1.0 - grid), 1e-3, 1.0)
    ce = float(-np.log(p[known]).mean()) if known.any() else math.nan
    return GridQuality(
        tp,
        fp,
        fn,
        precision,
        recall,
        f1,
        iou,
        _kappa(g_occ[known], p_occ[known]),
        float(known.mean()),
        free_ok,
        called_free,
        ce,
        tol,
    )


def _kappa(pred: np.ndarray, truth: np.ndarray) -> float:
    """Cohen's kappa of two boolean labelings."""
    n = pred.size
    if n == 0:
        return math.nan
    po = float((pred == truth).mean())
    pa, pb = float(pred.mean()), float(truth.mean())
    pe = pa * pb + (1 - pa) * (1 - pb)
    return (po - pe) / (1 - pe) if pe < 1 else math.nan


@dataclass(frozen=True)
class PathSafety:
    """The paper's path safety (eq. 28-29) against a pattern grid, in metres and in cells.

    ``min_cells`` / ``avg_cells`` are in cells of ``cell_size`` (the paper's 10 cm).
    """

    found: bool
    min_m: float
    avg_m: float
    min_cells: float
    avg_cells: float
    length_m: float
    samples: int
    collision: bool  # min_m below the robot radius
    below_diameter: bool  # the paper's criterion: min below the robot's diameter
    cell_size: float

    def as_dict(self) -> dict[str, float | int | bool]:
        """Plain data."""
        return asdict(self)


class Clearance:
    """Distance (m) from points of the world to the nearest obstacle cell centre of a pattern.

    A point is measured where it is, not at the centre of the pattern cell it falls in: a path
    planned on 10 cm cells runs along the corners of a 5 cm pattern's cells, and snapping it to
    a cell centre shifted it by half a pattern cell in both axes, so that the same door passed
    at the same distance from either jamb scored 0.50 m on one side and 0.45 m on the other. A
    point in an obstacle cell, or outside the pattern, has clearance 0 (``cell_floor`` decides
    the cell of a point on a border). The nearest obstacle centre of a point outside the
    obstacles is always on the obstacles' rim (a cell with a free 4-neighbour: from an inner
    one, the neighbour towards the point is nearer), so only the rim goes into the k-d tree.
    """

    def __init__(
        self, occupied: np.ndarray, origin: tuple[float, float], resolution: float
    ) -> None:
        self.occupied = np.asarray(occupied, bool)
        self.origin = (float(origin[0]), float(origin[1]))
        self.resolution = float(resolution)
        inner = ndimage.binary_erosion(self.occupied, _FOUR_CONN, border_value=1)
        rows, cols = np.nonzero(self.occupied & ~inner)
        centres = np.column_stack(
            [
                self.origin[0] + (cols + 0.5) * self.resolution,
                self.origin[1] + (rows + 0.5) * self.resolution,
            ]
        )
        self._tree = cKDTree(centres) if len(centres) else None

    def at(self, points: np.ndarray) -> np.ndarray:
        """Clearance (m) of each of ``points`` (n, 2) in the world; ``inf`` without obstacles."""
        pts = np.asarray(points, float).reshape(-1, 2)
        cols = cell_floor((pts[:, 0] - self.origin[0]) / self.resolution).astype(int)
        rows = cell_floor((pts[:, 1] - self.origin[1]) / self.resolution).astype(int)
        h, w = self.occupied.shape
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        clear = np.zeros(len(pts))
        inside[inside] = ~self.occupied[rows[inside], cols[inside]]
        if self._tree is None:
            clear[inside] = np.inf
        elif inside.any():
            clear[inside] = self._tree.query(pts[inside])[0]
        return clear


def path_safety(
    points: np.ndarray,
    clearance: Clearance,
    robot_radius: float,
    cell_size: float = 0.1,
) -> PathSafety:
    """Safety of a path (eq. 28: minimum, eq. 29: average clearance) on a pattern grid.

    ``points`` (n, 2) are the path's waypoints in the world (m); the path is sampled every half
    pattern cell between them so that it cannot step over a thin obstacle, and each sample is
    measured by ``clearance`` (see :class:`Clearance`: 0 in an obstacle or outside the pattern).
    The average is the mean over the samples (the printed eq. 29 divides a sum of n + 1 terms by
    n).
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    if pts.shape[0] == 0:
        nan = math.nan
        return PathSafety(False, nan, nan, nan, nan, 0.0, 0, False, False, cell_size)
    samples = densify(pts, clearance.resolution / 2.0)
    d = clearance.at(samples)
    seg = np.diff(pts, axis=0)
    length = float(np.hypot(seg[:, 0], seg[:, 1]).sum()) if len(pts) > 1 else 0.0
    lo, avg = float(d.min()), float(d.mean())
    return PathSafety(
        True,
        lo,
        avg,
        lo / cell_size,
        avg / cell_size,
        length,
        int(d.size),
        lo < robot_radius,
        lo < 2 * robot_radius,
        cell_size,
    )
