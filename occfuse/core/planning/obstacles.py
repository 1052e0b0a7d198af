"""The grid as the planner sees it (Section IV-A): obstacles, grown and softened (eq. 26).

Cells with ``P > occupied`` are obstacles, unknown cells count as obstacles unless
``unknown="free"``; obstacles are grown by the robot radius (Euclidean distance between cell
centres) and softened over the safe distance: eq. 26 run to convergence is one chessboard
distance transform.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from occfuse.core.planning.params import PlanParams

Cell = tuple[int, int]
"""A grid cell (row, col)."""

_FOUR_CONN = ndimage.generate_binary_structure(2, 1)


@dataclass(frozen=True)
class PlanningGrid:
    """The grid as the planner sees it; arrays are (rows, cols) like the occupancy grid.

    Attributes
    ----------
    obstacles
        bool, thresholded obstacles (unknown cells included by default), before growing.
    blocked
        bool, obstacles grown by the robot radius (the configuration-space obstacles).
    softened
        float64 ``M'`` of eq. 26 in [0, 1]; 1 on blocked cells, 0 everywhere without softening.
    clearance_m
        float64 distance (m) from each cell's centre to the nearest obstacle cell's centre
        (``inf`` when the grid has none).
    """

    obstacles: NDArray[np.bool_]
    blocked: NDArray[np.bool_]
    softened: NDArray[np.float64]
    clearance_m: NDArray[np.float64]

    @property
    def free(self) -> NDArray[np.bool_]:
        """Cells the robot's centre may occupy."""
        return ~self.blocked

    @property
    def factor(self) -> NDArray[np.float64]:
        """``1 - M'`` on free cells, 0 on blocked ones: the coefficient of eq. 27."""
        return np.where(self.blocked, 0.0, 1.0 - self.softened)


def prepare(
    occupancy: NDArray[np.floating], resolution_m: float, params: PlanParams
) -> PlanningGrid:
    """Threshold, grow by the robot radius and soften (eq. 26) an occupancy grid."""
    p = np.asarray(occupancy, dtype=np.float64)
    obstacles = p > params.occupied
    if params.unknown == "obstacle":
        obstacles |= p >= params.free
    if obstacles.any():
        clearance = ndimage.distance_transform_edt(~obstacles) * resolution_m
    else:
        clearance = np.full(p.shape, np.inf)
    blocked = clearance <= params.robot_radius_m + 1e-9 * resolution_m
    return PlanningGrid(
        obstacles, blocked, soften(blocked, resolution_m, params.safe_distance_m), clearance
    )


def soften(
    blocked: NDArray[np.bool_], resolution_m: float, safe_distance_m: float
) -> NDArray[np.float64]:
    """Eq. 26 run to convergence in one pass: ``M' = max(0, 1 - step · chessboard distance)``.

    The grey dilation by a 3x3 square minus ``step`` reaches, after k iterations, every cell
    within chessboard distance k of a blocked cell with ``1 - k · step``; the fixed point is the
    chessboard distance transform scaled. ``safe_distance_m = 0`` gives ``M' = M`` (no softening).
    """
    if safe_distance_m <= 0 or not blocked.any():
        return blocked.astype(np.float64)
    step = resolution_m / safe_distance_m
    dist = ndimage.distance_transform_cdt(~blocked, metric="chessboard")
    # below 1 on free cells even when step * dist rounds 1 - step * dist to 1 (a huge safe
    # distance): 1 - M' must stay > 0 there, or the solvers see no free cell
    return np.where(blocked, 1.0, np.clip(1.0 - step * dist, 0.0, np.nextafter(1.0, 0.0)))


def components(free: NDArray[np.bool_]) -> NDArray[np.int32]:
    """Labels of the 4-connected components of free cells (0 on blocked cells)."""
    labels, _ = ndimage.label(free, structure=_FOUR_CONN)
    return labels
