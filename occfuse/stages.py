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
            config, grid=dataclasses.replace(config.grid, resolution=resolution))
    if debug_dir is not None:
        from pathlib import Path

        Path(debug_dir).mkdir(parents=True, exist_ok=True)
    result = build_grid(log, sensors, config, filter_sonar, salvage, progress, camera, profile,
                        debug_dir, debug_frame)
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
    """``occfuse evaluate``: path safety (eq. 28-29) and, with a grid, its quality."""
    from occfuse.core.evaluation import clearance_map, grid_quality, path_safety
    from occfuse.core.grid import resample_nearest
    from occfuse.io.grids import load_grid
    from occfuse.io.paths import read_path_json

    path = read_path_json(path_file)
    pattern = load_grid(pattern_file)
    clear = clearance_map(pattern.occupancy > 0.5, pattern.spec.resolution_m)
    safety = path_safety(path.waypoints_m if path.found else path.waypoints_m[:0], clear,
                         pattern.spec.origin_m, pattern.spec.resolution_m, robot_radius,
                         cell_size).as_dict()
    result: dict[str, object] = {"path": str(path_file), "pattern": str(pattern_file),
                                 "robot_radius": robot_radius, "safety": safety}
    if grid_file is not None:
        grid = resample_nearest(load_grid(grid_file), pattern.spec)
        result["grid"] = str(grid_file)
        result["grid_quality"] = grid_quality(grid.occupancy, pattern.occupancy,
                                              tolerance).as_dict()
    return result
