"""What one pipeline job does: build the method's grid, plan on it, evaluate path and grid.

Runs in a worker process (or on a Dask worker): everything comes in the :class:`Job` as plain
data. Source grids (one sensor, or several in one grid, filtered or not) are cached on disk
under ``OUT/cache/`` by content hash, so the rows of a table that share a sonar grid build it
once; the cache entry is written atomically, so parallel jobs never see half a file.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from occfuse.build import BuildConfig, build_grid
from occfuse.config import parse_section, to_dict
from occfuse.core.evaluation import clearance_map, grid_quality, path_safety
from occfuse.core.grid import Grid, resample_nearest
from occfuse.core.planning.planner import PlanParams, cell_of, plan
from occfuse.errors import ConfigError, UsageError
from occfuse.fusion_methods import (
    FusionSection,
    Source,
    fuse_grids,
    get_method,
    rule_params,
    sources_for,
)
from occfuse.io.grids import load_grid, save_grid
from occfuse.io.paths import (
    overlay_pixels,
    path_document,
    potential_pixels,
    write_path_json,
    write_png,
)
from occfuse.pipeline import Job, code_identity, input_hash
from occfuse.stages import check_grid_against_pattern


def _build_config(stages: dict[str, Any]) -> BuildConfig:
    build = stages["build_grid"]
    conf = dict(build.get("config") or {})
    grid = dict(conf.get("grid") or {})
    grid.setdefault("resolution", build["resolution"])
    conf["grid"] = grid
    return parse_section(BuildConfig, conf, "stages.build-grid.config")


def _source_grid(job: Job, src: Source, config: BuildConfig, cache: Path) -> Grid:
    """A source grid, from the cache when the same log, sensors and config built it before."""
    inputs = {"log": input_hash(Path(job.inputs["log"]))}
    if "camera" in src.sensors and "camera" not in job.inputs:
        raise ConfigError(
            f"method {job.method['label']!r} uses the camera, which needs a camera file",
            hint="give inputs.calibration.camera (or calibrate from logs)",
        )
    if "camera" in src.sensors:
        inputs["camera"] = input_hash(Path(job.inputs["camera"]))
        profile = job.inputs.get("profile", "gaussian")
        inputs["profile"] = input_hash(Path(profile)) if Path(profile).is_file() else profile
    key = hashlib.sha256(
        json.dumps(
            {
                "v": code_identity(),
                "sensors": src.sensors,
                "filter": src.filter_sonar,
                "config": to_dict(config),
                "inputs": inputs,
            },
            sort_keys=True,
        ).encode()
    ).hexdigest()[:24]
    path = cache / f"{src.name}-{key}.npz"
    if path.exists():
        return load_grid(path)
    kwargs: dict[str, Any] = {}
    if "camera" in src.sensors:
        kwargs = {"camera": job.inputs["camera"], "profile": job.inputs.get("profile", "gaussian")}
    grid = build_grid(job.inputs["log"], src.sensors, config, src.filter_sonar, **kwargs).grid
    cache.mkdir(parents=True, exist_ok=True)
    save_grid(grid, path, overwrite=True)
    return grid


def method_grid(job: Job, config: BuildConfig, cache: Path) -> tuple[Grid, dict[str, Grid]]:
    """The grid of the job's method (a Table I row) and its source grids by name."""
    stages = job.params["stages"]
    fuse = stages["fuse"]
    section = FusionSection(
        method=job.method["method"], **{k: v for k, v in fuse.items() if v is not None}
    )
    method = get_method(job.method["method"])
    if len(job.method["sensors"]) == 1:  # a sensor alone: its own grid, nothing to fuse
        grid = _source_grid(job, Source(tuple(job.method["sensors"]), False), config, cache)
        return grid, {job.method["sensors"][0]: grid}
    sources = sources_for(method, job.method["sensors"])
    grids = [_source_grid(job, s, config, cache) for s in sources]
    names = [s.name for s in sources]
    if method.rule is None:
        return grids[0], {names[0]: grids[0]}
    grid, by_name = fuse_grids(grids, names, method.rule, rule_params(method, section))
    return grid, by_name


def run_job(job: Job) -> dict[str, Any]:
    """Build, plan and evaluate one job; write its outputs; return its metrics."""
    out = Path(job.out_dir)
    stages = job.params["stages"]
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    config = _build_config(stages)
    cache = out.parent.parent.parent / "cache"
    grid, _ = method_grid(job, config, cache)
    grid = Grid(
        grid.occupancy,
        grid.spec,
        grid.frame_id,
        {**grid.meta, "job": job.name, "method": job.method},
    )
    save_grid(grid, out / "grid.npz", overwrite=True)
    save_grid(grid, out / "grid.png", overwrite=True)
    timings["build_fuse"] = round(time.perf_counter() - t0, 3)

    metrics: dict[str, Any] = {"job": job.name, "situation": job.situation, "method": job.method}
    t1 = time.perf_counter()
    result = _plan(job, grid, stages["plan"], out)
    timings["plan"] = round(time.perf_counter() - t1, 3)
    metrics["plan"] = result

    t2 = time.perf_counter()
    if "pattern" in job.inputs:
        metrics.update(_evaluate(job, grid, result, stages["evaluate"]))
    timings["evaluate"] = round(time.perf_counter() - t2, 3)
    metrics["_timings"] = timings
    return metrics


def _plan(job: Job, grid: Grid, params: dict[str, Any], out: Path) -> dict[str, Any]:
    start, goal = job.params.get("start"), job.params.get("goal")
    if start is None or goal is None:
        raise ConfigError(
            f"situation {job.situation} has no start and goal to plan between",
            hint="add start: [x, y] and goal: [x, y] to inputs.situations",
        )
    pp = PlanParams(
        robot_radius_m=params["robot_radius"],
        safe_distance_m=params["safe_distance"],
        solver=params["solver"],
        unknown="obstacle" if params["unknown_is_obstacle"] else "free",
    )
    s_cell = cell_of(grid.spec, tuple(start), "start")
    g_cell = cell_of(grid.spec, tuple(goal), "goal")
    t0 = time.perf_counter()
    try:
        result = plan(grid.occupancy, grid.spec.resolution_m, s_cell, g_cell, pp)
    except UsageError as err:  # start/goal blocked on this grid: the method failed, not the job
        return {"found": False, "error": str(err), "waypoints_m": []}
    doc = path_document(
        result,
        grid.spec,
        tuple(start),
        tuple(goal),
        {"path": str(out / "grid.npz")},
        time.perf_counter() - t0,
    )
    write_path_json(out / "path.json", doc, overwrite=True)
    write_png(
        out / "overlay.png",
        overlay_pixels(grid.occupancy, result.grid, result.path),
        overwrite=True,
    )
    write_png(out / "potential.png", potential_pixels(result.log_potential), overwrite=True)
    return {
        "found": result.found,
        "length_m": doc["length_m"],
        "waypoints_m": doc["waypoints"]["world_m"],
        "warnings": doc["warnings"],
    }


def _evaluate(
    job: Job, grid: Grid, planned: dict[str, Any], params: dict[str, Any]
) -> dict[str, Any]:
    pattern = load_grid(job.inputs["pattern"])
    check_grid_against_pattern(pattern, job.inputs["pattern"], grid, job.name)
    occupied = pattern.occupancy > 0.5
    clear = clearance_map(occupied, pattern.spec.resolution_m)
    pts = np.asarray(planned.get("waypoints_m") or [], float).reshape(-1, 2)
    safety: dict[str, Any]
    if planned.get("found"):
        safety = path_safety(
            pts,
            clear,
            pattern.spec.origin_m,
            pattern.spec.resolution_m,
            params["robot_radius"],
            params["cell_size"],
        ).as_dict()
    else:
        safety = {
            "found": False,
            "min_cells": math.nan,
            "avg_cells": math.nan,
            "min_m": math.nan,
            "avg_m": math.nan,
            "collision": None,
        }
    on_pattern = resample_nearest(grid, pattern.spec)
    quality = grid_quality(on_pattern.occupancy, pattern.occupancy, params["tolerance"]).as_dict()
    return {"safety": safety, "grid_quality": quality}
