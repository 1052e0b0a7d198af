"""The entry point: :func:`plan` a path on an occupancy grid; :class:`Plan`, :func:`cell_of`.

:class:`PlanParams` and :class:`PlanningGrid` are exported from here too, so that a caller needs
this one module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from occfuse.core.grid import GridSpec
from occfuse.core.planning.ascent import ascend
from occfuse.core.planning.gradient import gradient_path
from occfuse.core.planning.harmonic import Progress, no_progress
from occfuse.core.planning.obstacles import Cell, PlanningGrid, components, prepare
from occfuse.core.planning.params import PlanParams
from occfuse.core.planning.solvers import SOLVERS
from occfuse.errors import UsageError

__all__ = ["Cell", "Plan", "PlanParams", "PlanningGrid", "cell_of", "plan"]


@dataclass(frozen=True)
class Plan:
    """A planning result.

    Attributes
    ----------
    found
        Whether start and goal are connected (then ``path`` runs from start to goal).
    path
        (n, 2) int64 cells (row, col) of the 8-neighbour ascent, start first; empty when not
        found.
    points
        (m, 2) float64 the path given, in cell coordinates (row, col; whole numbers are cell
        centres), start first and goal last: along the field's gradient (``params.path``
        ``gradient``, see :mod:`~occfuse.core.planning.gradient`) or ``path``'s cells.
    log_potential
        (rows, cols) float64 ``ln U`` with ``U(goal) = 1``; ``-inf`` where U = 0.
    grid
        The preprocessed grid the plan was made on.
    completed_steps
        Cells the walk added by search after stalling (0 when pure ascent reached the goal).
    """

    found: bool
    start: Cell
    goal: Cell
    path: NDArray[np.int64]
    log_potential: NDArray[np.float64]
    grid: PlanningGrid
    params: PlanParams
    resolution_m: float
    iterations: int
    completed_steps: int
    warnings: tuple[str, ...]
    points: NDArray[np.float64]

    @property
    def point_cells(self) -> NDArray[np.int64]:
        """The cell of each of ``points`` (the nearest centre; on a border, the cell above)."""
        return np.floor(self.points + 0.5).astype(np.int64).reshape(-1, 2)

    @property
    def length_m(self) -> float:
        """Length of the path (the polyline through ``points``) in metres."""
        if len(self.points) < 2:
            return 0.0
        steps = np.hypot(*np.diff(self.points, axis=0).T)
        return float(steps.sum() * self.resolution_m)

    @property
    def min_clearance_m(self) -> float:
        """Smallest distance from the cell of a point of the path to an obstacle cell (centres),
        in metres."""
        if len(self.points) == 0:
            return math.nan
        cells = self.point_cells
        return float(self.grid.clearance_m[cells[:, 0], cells[:, 1]].min())


def cell_of(spec: GridSpec, xy: tuple[float, float], name: str) -> Cell:
    """The cell (row, col) holding world point ``xy``; a :class:`UsageError` outside the grid."""
    row, col = (int(v) for v in spec.world_to_cell(xy[0], xy[1]))
    if not bool(spec.contains(row, col)):
        raise UsageError(
            f"{name} ({xy[0]:g}, {xy[1]:g}) m is cell [{row}, {col}], outside the "
            f"grid of {spec.shape[0]}x{spec.shape[1]} cells covering "
            f"x {spec.extent[0]:g}..{spec.extent[2]:g} m, "
            f"y {spec.extent[1]:g}..{spec.extent[3]:g} m"
        )
    return row, col


def _check_cell(name: str, cell: Cell, grid: PlanningGrid, params: PlanParams) -> None:
    """A :class:`UsageError` naming ``cell`` if it is outside the grid or not free."""
    rows, cols = grid.blocked.shape
    r, c = cell
    if not (0 <= r < rows and 0 <= c < cols):
        raise UsageError(f"{name} cell [{r}, {c}] is outside the grid of {rows}x{cols} cells")
    if grid.obstacles[r, c]:
        raise UsageError(
            f"{name} cell [{r}, {c}] is an obstacle (or unknown, planned as one)",
            hint="choose a free cell, or pass --unknown free",
        )
    if grid.blocked[r, c]:
        raise UsageError(
            f"{name} cell [{r}, {c}] is {grid.clearance_m[r, c]:.3g} m from an "
            f"obstacle, inside it grown by the robot radius "
            f"{params.robot_radius_m:g} m",
            hint="choose a cell farther from it",
        )


def plan(
    occupancy: NDArray[np.floating],
    resolution_m: float,
    start: Cell,
    goal: Cell,
    params: PlanParams | None = None,
    progress: Progress | None = None,
    full_field: bool = True,
) -> Plan:
    """Plan a path on an occupancy grid from cell ``start`` to cell ``goal`` (Section IV).

    ``progress(fraction)``, if given, is called as the potential is solved (see
    :class:`~occfuse.core.planning.solvers.Solver`). Without ``full_field`` the solver may
    stop once the path is determined: the path is the same, cell for cell, but the potential
    is left at U = 0 where it lies below U(start) (``exact`` and ``fast``).

    Raises
    ------
    UsageError
        Start or goal outside the grid or inside a grown obstacle (the message names the cell).
    """
    params = params or PlanParams()
    grid = prepare(occupancy, resolution_m, params)
    start, goal = (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))
    _check_cell("start", start, grid, params)
    _check_cell("goal", goal, grid, params)
    solver = SOLVERS[params.solver]
    field = solver(
        grid.free,
        grid.factor,
        goal,
        start,
        progress=progress or no_progress,
        partial=not full_field,
    )
    labels = components(grid.free)
    found = bool(labels[start] == labels[goal])
    path, completed = (
        ascend(field.log_u, grid.free, start, goal)
        if found
        else (np.empty((0, 2), dtype=np.int64), 0)
    )
    notes = field.warnings
    if completed:
        notes += (
            f"{params.solver}: the ascent stalled; {completed} cells of the path were "
            "completed by search",
        )
    points = path.astype(np.float64)
    if found and params.path == "gradient":
        points, along = gradient_path(field.log_u, grid.free, path)
        if not along:
            notes += (f"{params.solver}: the walk along the gradient stalled; the path is the "
                      "8-neighbour ascent's",)  # fmt: skip
    return Plan(
        found,
        start,
        goal,
        path,
        field.log_u,
        grid,
        params,
        float(resolution_m),
        field.iterations,
        completed,
        notes,
        points,
    )
