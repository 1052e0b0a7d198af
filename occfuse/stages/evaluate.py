"""``evaluate``: the safety of a path (eq. 28-29) and the quality of a grid, against a pattern.

A pattern is the ground-truth grid of the situation (the simulator writes one beside each log).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from occfuse.core.evaluation import Clearance, grid_quality, path_safety
from occfuse.core.grid import Grid, resample_nearest
from occfuse.errors import GridError, short_repr
from occfuse.io import jsonout
from occfuse.io.atomic import check_outputs, write_text_atomic
from occfuse.io.grids import load_grid_input
from occfuse.io.paths import PathFile, read_path_json
from occfuse.io.stdio import check_stdin_once, refuse_output_stdio

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class EvaluateParams:
    """The robot radius (m; a collision below it), the cell size the safety is reported in (m;
    the paper's 10 cm) and the tolerance (pattern cells) for matching occupied cells of a grid."""

    robot_radius: float = 0.2
    cell_size: float = 0.1
    tolerance: int = 1


@dataclass
class EvaluateResult:
    """The path's safety and, with a grid, its quality; warnings for a path partly outside."""

    path: str | None
    pattern: str
    params: EvaluateParams
    safety: dict[str, Any]
    grid: str | None = None
    grid_quality: dict[str, Any] | None = None
    warnings: list[str] = field(default_factory=list)

    def document(self) -> dict[str, Any]:
        """What ``evaluate --json`` prints and ``evaluate -o`` writes (``metrics.json``)."""
        doc: dict[str, Any] = {
            "path": self.path,
            "pattern": self.pattern,
            "robot_radius": self.params.robot_radius,
            "safety": self.safety,
        }
        if self.grid is not None:
            doc["grid"] = self.grid
            doc["grid_quality"] = self.grid_quality
        doc["warnings"] = self.warnings
        return doc


def evaluate(
    path: PathFile | None,
    path_name: str | None,
    pattern: Grid,
    pattern_name: str,
    grid: Grid | None = None,
    grid_name: str | None = None,
    params: EvaluateParams | None = None,
) -> EvaluateResult:
    """Score ``path`` (``None``: no path was planned, scored as not found) and ``grid``.

    Raises
    ------
    GridError
        The path or the grid is in another frame than the pattern, lies wholly outside it, or
        the grid does not overlap it: the numbers would measure nothing.
    """
    params = params or EvaluateParams()
    found = path is not None and path.found
    warnings: list[str] = []
    if path is not None:
        warnings = check_against_pattern(
            pattern,
            pattern_name,
            path_name or "",
            path.waypoints_m if path.found else None,
            (path.document.get("grid") or {}).get("frame_id"),
        )
    clear = Clearance(pattern.occupancy > 0.5, pattern.spec.origin_m, pattern.spec.resolution_m)
    points = path.waypoints_m if path is not None and found else np.zeros((0, 2))
    safety = path_safety(points, clear, params.robot_radius, params.cell_size).as_dict()
    result = EvaluateResult(path_name, pattern_name, params, safety, warnings=warnings)
    if grid is not None:
        check_grid_against_pattern(pattern, pattern_name, grid, grid_name or "")
        on_pattern = resample_nearest(grid, pattern.spec)
        result.grid = grid_name
        result.grid_quality = grid_quality(
            on_pattern.occupancy, pattern.occupancy, params.tolerance
        ).as_dict()
    return result


def evaluate_to_files(
    path_file: PathLike | None,
    pattern_file: PathLike,
    grid_file: PathLike | None = None,
    params: EvaluateParams | None = None,
    output: PathLike | None = None,
    overwrite: bool = False,
) -> EvaluateResult:
    """``occfuse evaluate``: read the path, pattern and grid files, score, write ``output``.

    ``path_file`` ``None`` scores a job whose planning failed (its grid only). One of the
    inputs may be ``-``, read from standard input (a path.json, or a grid .npz).
    """
    check_stdin_once([path_file, pattern_file, grid_file])
    refuse_output_stdio("-o", output, "print the metrics to standard output with --json")
    if output is not None:
        check_outputs([output], overwrite, [path_file, pattern_file, grid_file])
    path = read_path_json(path_file) if path_file is not None else None
    pattern = load_grid_input(pattern_file)[0]
    grid = load_grid_input(grid_file)[0] if grid_file is not None else None
    result = evaluate(
        path,
        None if path_file is None else str(path_file),
        pattern,
        str(pattern_file),
        grid,
        None if grid_file is None else str(grid_file),
        params,
    )
    if output is not None:
        write_metrics(output, result, overwrite)
    return result


def write_metrics(output: PathLike, result: EvaluateResult, overwrite: bool = False) -> None:
    """Write the evaluation's document as strict JSON, atomically."""
    write_text_atomic(output, jsonout.dumps(result.document(), indent=2) + "\n", overwrite)


def check_against_pattern(
    pattern: Grid,
    pattern_file: PathLike,
    path_file: PathLike,
    waypoints_m: object | None,
    frame_id: object | None,
) -> list[str]:
    """Check a path can be scored on ``pattern``; the warnings for a path partly outside it.

    Raises
    ------
    GridError
        The path's grid frame differs from the pattern's, or every waypoint lies outside it.
    """
    if frame_id is not None and frame_id != pattern.frame_id:
        raise GridError(
            f"the path was planned in frame {short_repr(frame_id, 60)} but the pattern "
            f"{pattern_file} is in {short_repr(pattern.frame_id, 60)}",
            path_file,
            "evaluate against a pattern of the same map",
        )
    if waypoints_m is None:
        return []
    pts = np.asarray(waypoints_m, float).reshape(-1, 2)
    if pts.shape[0] == 0:
        return []
    rows, cols = pattern.spec.world_to_cell(pts[:, 0], pts[:, 1])
    outside = int((~pattern.spec.contains(rows, cols)).sum())
    xmin, ymin, xmax, ymax = pattern.spec.extent
    if outside == pts.shape[0]:
        raise GridError(
            f"every waypoint lies outside the pattern {pattern_file} (x {xmin:g} .. "
            f"{xmax:g} m, y {ymin:g} .. {ymax:g} m)",
            path_file,
            "evaluate against the pattern of the map the path was planned on",
        )
    if outside:
        return [
            f"{outside} of {pts.shape[0]} waypoints lie outside the pattern (x {xmin:g} .. "
            f"{xmax:g} m, y {ymin:g} .. {ymax:g} m): scored at clearance 0"
        ]
    return []


def check_grid_against_pattern(
    pattern: Grid, pattern_file: PathLike, grid: Grid, grid_file: PathLike
) -> None:
    """Check a grid can be scored on ``pattern``: same frame, and some cells in common.

    Raises
    ------
    GridError
        The frames differ, or the grid's extent does not overlap the pattern's.
    """
    if grid.frame_id != pattern.frame_id:
        raise GridError(
            f"frame {short_repr(grid.frame_id, 60)} differs from the pattern's "
            f"{short_repr(pattern.frame_id, 60)} ({pattern_file})",
            grid_file,
            "evaluate against a pattern of the same map",
        )
    ax0, ay0, ax1, ay1 = grid.spec.extent
    bx0, by0, bx1, by1 = pattern.spec.extent
    if min(ax1, bx1) <= max(ax0, bx0) or min(ay1, by1) <= max(ay0, by0):
        raise GridError(
            f"the grid (x {ax0:g} .. {ax1:g} m, y {ay0:g} .. {ay1:g} m) does not "
            f"overlap the pattern {pattern_file} (x {bx0:g} .. {bx1:g} m, y "
            f"{by0:g} .. {by1:g} m)",
            grid_file,
            "check the grid's origin: is it of the same map?",
        )
