"""``plan``: a path on a grid by the harmonic potential field of the paper's Section IV."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from occfuse.core.grid import Grid, GridSpec
from occfuse.core.planning.planner import Plan, PlanParams, cell_of, plan
from occfuse.errors import NoPathError, OccfuseError, UsageError
from occfuse.io.atomic import check_outputs
from occfuse.io.grids import load_grid_input
from occfuse.io.paths import (
    overlay_pixels,
    path_document,
    potential_pixels,
    write_path_csv,
    write_path_json,
    write_png,
)
from occfuse.io.stdio import check_stdin_once, is_stdio, refuse_output_stdio

StrPath = str | os.PathLike[str]


@dataclass
class PlanResult:
    """A plan on a grid: the planner's result, the ``path.json`` document, the time it took."""

    plan: Plan
    document: dict[str, Any]
    seconds: float

    @property
    def found(self) -> bool:
        """Whether start and goal are connected."""
        return self.plan.found


@dataclass(frozen=True)
class PlanOutputs:
    """``plan``'s files: the path (``PATH.json``) and, optionally, x,y waypoints as CSV, the grid
    with grown obstacles and the path (PNG), ``ln U`` as an image (PNG), and the grid with the
    path as ``/map`` and ``/plan`` in an MCAP file (for Foxglove or RViz)."""

    output: StrPath
    csv: StrPath | None = None
    png: StrPath | None = None
    potential: StrPath | None = None
    overwrite: bool = False
    mcap_out: StrPath | None = None

    def check(self, inputs: Iterable[StrPath | None] = ()) -> None:
        """Refuse outputs that exist (without ``overwrite``), or are ``inputs``, before any work.

        ``output`` may be ``-`` (the path JSON on standard output); the others may not.
        """
        for option, value in (("--csv", self.csv), ("--png", self.png)):
            refuse_output_stdio(option, value, "only -o can go to standard output")
        refuse_output_stdio("--potential", self.potential, "only -o can go to standard output")
        refuse_output_stdio("--mcap-out", self.mcap_out, "MCAP is written with seeks")
        files = [self.output, self.csv, self.png, self.potential, self.mcap_out]
        check_outputs([f for f in files if not is_stdio(f)], self.overwrite, inputs)


def plan_on_grid(
    grid: Grid,
    start: tuple[float, float],
    goal: tuple[float, float],
    params: PlanParams | None = None,
    cells: bool = False,
    grid_source: dict[str, Any] | None = None,
    progress: Callable[[float], None] | None = None,
    full_field: bool = True,
) -> PlanResult:
    """Plan from ``start`` to ``goal`` on ``grid``.

    ``start``/``goal`` are world (x, y) in metres, or (row, col) cells with ``cells=True``;
    ``grid_source`` (file, hash) is recorded in the document; ``progress(fraction)`` is called
    as the potential is solved. Without ``full_field`` the potential is solved only as far as
    the path needs (see :func:`~occfuse.core.planning.planner.plan`).

    Raises
    ------
    UsageError
        Start or goal outside the grid or in a grown obstacle.
    """
    spec = grid.spec
    s_cell, g_cell, s_m, g_m = _ends(spec, start, goal, cells)
    t0 = time.perf_counter()
    result = plan(grid.occupancy, spec.resolution_m, s_cell, g_cell, params, progress, full_field)
    seconds = time.perf_counter() - t0
    return PlanResult(result, path_document(result, spec, s_m, g_m, grid_source), seconds)


def plan_to_files(
    grid_path: StrPath,
    start: tuple[float, float],
    goal: tuple[float, float],
    outputs: PlanOutputs,
    params: PlanParams | None = None,
    cells: bool = False,
    progress: Callable[[float], None] | None = None,
) -> PlanResult:
    """``occfuse plan``: load a grid, plan, write the path and the optional files.

    ``progress(fraction)`` is called as the potential is solved.

    Raises
    ------
    UsageError
        Start or goal outside the grid or in a grown obstacle (before anything is written).
    NoPathError
        Start and goal are not connected; the path file (and the images) are written first
        with ``found: false``.
    """
    check_stdin_once([grid_path])
    outputs.check([grid_path])
    grid, sha256 = load_grid_input(grid_path)
    source = {"path": str(grid_path), "sha256": sha256, "frame_id": grid.frame_id}
    try:
        # the potential everywhere only when its image is asked for; the path is the same
        full = outputs.potential is not None
        result = plan_on_grid(grid, start, goal, params, cells, source, progress, full)
    except MemoryError as err:  # the exact solver's factorisations on a very large grid
        rows, cols = grid.spec.shape
        solver = (params or PlanParams()).solver
        raise OccfuseError(
            f"out of memory planning on {rows}x{cols} cells with the {solver} solver",
            grid_path,
            "use --solver fast, or a coarser grid (build-grid --resolution)",
        ) from err
    write_plan(result, grid, outputs)
    if not result.found:
        s_cell, g_cell = result.plan.start, result.plan.goal
        raise NoPathError(
            f"no path from start cell {list(s_cell)} to goal cell {list(g_cell)}: they are not "
            f"connected in the free space grown by the robot radius "
            f"{result.plan.params.robot_radius_m:g} m",
            grid_path,
            f"{_where(outputs.output)} records found: false; try a smaller --robot-radius or "
            "--unknown free",
        )
    return result


def _where(output: StrPath) -> str:
    """An output's name for messages (``-`` is standard output)."""
    return "the path on standard output" if is_stdio(output) else str(output)


def write_plan(result: PlanResult, grid: Grid, outputs: PlanOutputs) -> None:
    """The path file, the CSV (only its header when no path was found) and the images.

    A path going to standard output (``-``) is written last, after every file.
    """
    plan_ = result.plan
    to_stdout = is_stdio(outputs.output)
    if not to_stdout:
        write_path_json(outputs.output, result.document, outputs.overwrite)
    x, y = grid.spec.cell_to_world(plan_.points[:, 0], plan_.points[:, 1])
    if outputs.csv is not None:
        write_path_csv(outputs.csv, np.c_[x, y], outputs.overwrite)
    if outputs.png is not None:
        pixels = overlay_pixels(grid.occupancy, plan_.grid, plan_.point_cells)
        write_png(outputs.png, pixels, outputs.overwrite)
    if outputs.potential is not None:
        write_png(outputs.potential, potential_pixels(plan_.log_potential), outputs.overwrite)
    if outputs.mcap_out is not None:
        from occfuse.io.grid_mcap import save_plan_mcap  # (mcap's writer: loaded when asked for)

        save_plan_mcap(grid, np.c_[x, y], outputs.mcap_out, outputs.overwrite)
    if to_stdout:
        write_path_json(outputs.output, result.document)


def _ends(
    spec: GridSpec, start: tuple[float, float], goal: tuple[float, float], cells: bool
) -> tuple[tuple[int, int], tuple[int, int], tuple[float, float], tuple[float, float]]:
    """Start and goal cells and world points."""
    if cells:
        for name, value in (("start", start), ("goal", goal)):
            if any(v != int(v) for v in value):
                raise UsageError(
                    f"--{name} {value[0]:g},{value[1]:g}: cells are whole numbers ROW,COL",
                    hint="drop --cells to give metres",
                )
        s, g = (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))
        sm, gm = (spec.cell_to_world(*s), spec.cell_to_world(*g))
        return s, g, (float(sm[0]), float(sm[1])), (float(gm[0]), float(gm[1]))
    return cell_of(spec, start, "start"), cell_of(spec, goal, "goal"), start, goal
