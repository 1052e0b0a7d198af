"""Stages that join configuration, files and the core: what each command does, importable.

Each function checks every output before doing any work, so a run that would clobber a file
(without ``overwrite``) fails at once, and writes each output atomically.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterable

from occfuse.build import BuildResult, build_grid, load_build_config
from occfuse.core.grid import Grid
from occfuse.io.atomic import check_outputs
from occfuse.io.grid_mcap import save_grid_mcap
from occfuse.io.grids import save_grid

PathLike = str | os.PathLike[str]


def write_grid_outputs(
    grid: Grid,
    output: PathLike,
    png: PathLike | None = None,
    map_yaml: PathLike | None = None,
    mcap_out: PathLike | None = None,
    overwrite: bool = False,
) -> None:
    """Write a grid to its main output and the optional viewing formats."""
    save_grid(grid, output, overwrite)
    if png is not None:
        save_grid(grid, png, overwrite)
    if map_yaml is not None:
        save_grid(grid, map_yaml, overwrite)
    if mcap_out is not None:
        save_grid_mcap(grid, mcap_out, overwrite)


def grid_output_paths(
    output: PathLike, png: PathLike | None, map_yaml: PathLike | None, mcap_out: PathLike | None
) -> list[PathLike]:
    """Every file the grid outputs will create (sidecars included), to check up front."""
    from pathlib import Path

    paths: list[PathLike] = [output]
    for extra in (png, map_yaml, mcap_out):
        if extra is not None:
            paths.append(extra)
    for p in list(paths):
        suffix = Path(p).suffix.lower()
        if suffix == ".png":
            paths.append(Path(p).with_suffix(".yaml"))
        elif suffix in (".yaml", ".yml"):
            paths.append(Path(p).with_suffix(".pgm"))
    return paths


def build_grid_to_files(
    log: PathLike,
    sensors: Iterable[str],
    output: PathLike,
    config_path: PathLike | None = None,
    png: PathLike | None = None,
    map_yaml: PathLike | None = None,
    mcap_out: PathLike | None = None,
    filter_sonar: bool = False,
    resolution: float | None = None,
    salvage: bool = False,
    overwrite: bool = False,
    progress: Callable[[float], None] | None = None,
    camera: PathLike | None = None,
    profile: str = "gaussian",
    debug_dir: PathLike | None = None,
    debug_frame: int = 0,
) -> BuildResult:
    """``occfuse build-grid``: build the grid of ``sensors`` from ``log`` and write it."""
    check_outputs(grid_output_paths(output, png, map_yaml, mcap_out), overwrite)
    config = load_build_config(config_path)
    if resolution is not None:
        config = dataclasses.replace(
            config, grid=dataclasses.replace(config.grid, resolution=resolution)
        )
    if debug_dir is not None:
        from pathlib import Path

        Path(debug_dir).mkdir(parents=True, exist_ok=True)
    result = build_grid(
        log,
        sensors,
        config,
        filter_sonar,
        salvage,
        progress,
        camera,
        profile,
        debug_dir,
        debug_frame,
    )
    write_grid_outputs(result.grid, output, png, map_yaml, mcap_out, overwrite)
    return result


def evaluate_files(
    path_file: PathLike,
    pattern_file: PathLike,
    grid_file: PathLike | None = None,
    robot_radius: float = 0.2,
    cell_size: float = 0.1,
    tolerance: int = 1,
) -> dict[str, object]:
    """``occfuse evaluate``: path safety (eq. 28-29) and, with a grid, its quality.

    The result's ``warnings`` say how much of the path lies outside the pattern (counted at
    clearance 0, as a collision would be).

    Raises
    ------
    GridError
        The path or the grid is in another frame than the pattern, lies wholly outside it, or
        the grid does not overlap it: the numbers would measure nothing.
    """
    from occfuse.core.evaluation import clearance_map, grid_quality, path_safety
    from occfuse.core.grid import resample_nearest
    from occfuse.io.grids import load_grid
    from occfuse.io.paths import read_path_json

    path = read_path_json(path_file)
    pattern = load_grid(pattern_file)
    warnings = check_against_pattern(
        pattern,
        pattern_file,
        path_file,
        path.waypoints_m if path.found else None,
        (path.document.get("grid") or {}).get("frame_id"),
    )
    clear = clearance_map(pattern.occupancy > 0.5, pattern.spec.resolution_m)
    safety = path_safety(
        path.waypoints_m if path.found else path.waypoints_m[:0],
        clear,
        pattern.spec.origin_m,
        pattern.spec.resolution_m,
        robot_radius,
        cell_size,
    ).as_dict()
    result: dict[str, object] = {
        "path": str(path_file),
        "pattern": str(pattern_file),
        "robot_radius": robot_radius,
        "safety": safety,
    }
    if grid_file is not None:
        loaded = load_grid(grid_file)
        check_grid_against_pattern(pattern, pattern_file, loaded, grid_file)
        grid = resample_nearest(loaded, pattern.spec)
        result["grid"] = str(grid_file)
        result["grid_quality"] = grid_quality(
            grid.occupancy, pattern.occupancy, tolerance
        ).as_dict()
    result["warnings"] = warnings
    return result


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
    import numpy as np

    from occfuse.errors import GridError

    if frame_id is not None and frame_id != pattern.frame_id:
        raise GridError(
            f"the path was planned in frame {frame_id!r} but the pattern "
            f"{pattern_file} is in {pattern.frame_id!r}",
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
    from occfuse.errors import GridError

    if grid.frame_id != pattern.frame_id:
        raise GridError(
            f"frame {grid.frame_id!r} differs from the pattern's "
            f"{pattern.frame_id!r} ({pattern_file})",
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
