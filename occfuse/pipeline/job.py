"""What one pipeline job does: the method's grid, a path on it, the path and grid scored.

Each step is the stage function its command calls, writing the same files: the grid as
``occfuse build-grid`` (one sensor) or ``occfuse fuse LOG`` (several) writes it, ``path.json``
as ``occfuse plan`` does, ``metrics.json`` as ``occfuse evaluate -o`` does. So a job's files are
byte for byte those of the equivalent chain of commands.

Runs in a worker process (or on a Dask worker): everything comes in the :class:`Job` as plain
data. Source grids (one sensor, or several in one grid, filtered or not) are cached on disk
under ``OUT/cache/`` by content hash, so the rows of a table that share a sonar grid build it
once; the cache entry is written atomically, so parallel jobs never see half a file.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path
from typing import Any

from occfuse.config import parse_section, to_dict
from occfuse.core.fusion.methods import FusionSection, Source
from occfuse.core.grid import Grid
from occfuse.core.planning.params import PlanParams
from occfuse.errors import ConfigError, NoPathError, UsageError
from occfuse.io.grids import load_grid, save_grid
from occfuse.pipeline.jobs import Job, code_identity, input_hash
from occfuse.stages.build_config import BuildConfig
from occfuse.stages.build_grid import CameraInputs, build_sources
from occfuse.stages.evaluate import EvaluateParams, evaluate_to_files
from occfuse.stages.fuse import fuse_log
from occfuse.stages.outputs import GridOutputs
from occfuse.stages.plan import PlanOutputs, plan_to_files


def build_config(stages: dict[str, Any]) -> BuildConfig:
    """The build-grid config of a job: the stage's config with its resolution."""
    build = stages["build_grid"]
    conf = dict(build.get("config") or {})
    grid = dict(conf.get("grid") or {})
    grid.setdefault("resolution", build["resolution"])
    conf["grid"] = grid
    return parse_section(BuildConfig, conf, "stages.build-grid.config")


def fusion_section(job: Job) -> FusionSection:
    """The fusion section of a job: its method, and the fuse stage's parameters where given."""
    fuse = job.params["stages"]["fuse"]
    given = {k: v for k, v in fuse.items() if v is not None}
    return FusionSection(method=job.method["method"], **given)


class DiskCache:
    """Source grids under ``folder``, by a hash of the code, sensors, config and input files."""

    def __init__(self, job: Job, config: BuildConfig, folder: Path) -> None:
        self.folder = folder
        inputs = {"log": input_hash(Path(job.inputs["log"]))}
        if "camera" in job.inputs:
            inputs["camera"] = input_hash(Path(job.inputs["camera"]))
            profile = job.inputs.get("profile", "gaussian")
            inputs["profile"] = input_hash(Path(profile)) if Path(profile).is_file() else profile
        self.base = {"v": code_identity(), "config": to_dict(config), "inputs": inputs}

    def _path(self, source: Source) -> Path:
        content = {**self.base, "sensors": source.sensors, "filter": source.filter_sonar}
        if "camera" not in source.sensors:
            content["inputs"] = {"log": self.base["inputs"]["log"]}
        text = json.dumps(content, sort_keys=True)
        key = hashlib.sha256(text.encode()).hexdigest()[:24]
        return self.folder / f"{source.name}-{key}.npz"

    def load(self, source: Source) -> Grid | None:
        path = self._path(source)
        return load_grid(path) if path.exists() else None

    def store(self, source: Source, grid: Grid) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        save_grid(grid, self._path(source), overwrite=True)


def method_grid(job: Job, config: BuildConfig, cache: DiskCache | None = None) -> Grid:
    """The grid of the job's method (a Table I row): ``build-grid``'s for one sensor, else
    ``fuse LOG``'s."""
    sensors = tuple(job.method["sensors"])
    camera = None
    if "camera" in sensors:
        if "camera" not in job.inputs:
            raise ConfigError(
                f"method {job.method['label']!r} uses the camera, which needs a camera file",
                hint="give inputs.calibration.camera (or calibrate from logs)",
            )
        camera = CameraInputs(job.inputs["camera"], job.inputs.get("profile", "gaussian"))
    log = job.inputs["log"]
    if len(sensors) == 1:  # a sensor alone: its own grid, nothing to fuse
        source = Source(sensors, False)
        return build_sources(log, [source], config, camera=camera, cache=cache)[source.name].grid
    section = fusion_section(job)
    return fuse_log(log, sensors, None, config, section, camera=camera, cache=cache).grid


def run_job(job: Job) -> dict[str, Any]:
    """Build, plan and evaluate one job and write its files; return the plan and the timings."""
    out = Path(job.out_dir)
    stages = job.params["stages"]
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    config = build_config(stages)
    cache = DiskCache(job, config, out.parent.parent.parent / "cache")
    grid = method_grid(job, config, cache)
    grid_file = out / "grid.npz"
    GridOutputs(grid_file, png=out / "grid.png", overwrite=True).write(grid)
    timings["build_fuse"] = round(time.perf_counter() - t0, 3)

    t1 = time.perf_counter()
    planned = _plan(job, grid_file, stages["plan"], out)
    timings["plan"] = round(time.perf_counter() - t1, 3)

    t2 = time.perf_counter()
    if "pattern" in job.inputs:
        ev = stages["evaluate"]
        evaluate_to_files(
            out / "path.json" if "error" not in planned else None,
            job.inputs["pattern"],
            grid_file,
            EvaluateParams(ev["robot_radius"], ev["cell_size"], ev["tolerance"]),
            out / "metrics.json",
            overwrite=True,
        )
    timings["evaluate"] = round(time.perf_counter() - t2, 3)
    return {"plan": planned, "_timings": timings}


def _plan(job: Job, grid_file: Path, params: dict[str, Any], out: Path) -> dict[str, Any]:
    """``occfuse plan`` on the job's grid; a start or goal the grid blocks is the method's
    failure (recorded), not the job's."""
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
        path=params["path"],
        unknown="obstacle" if params["unknown_is_obstacle"] else "free",
    )
    outputs = PlanOutputs(
        out / "path.json", png=out / "overlay.png", potential=out / "potential.png", overwrite=True
    )
    try:
        result = plan_to_files(grid_file, tuple(start), tuple(goal), outputs, pp)
        doc = result.document
    except NoPathError:
        doc = json.loads((out / "path.json").read_text())
    except UsageError as err:  # start/goal blocked on this grid: the method failed, not the job
        for stale in (outputs.output, outputs.png, outputs.potential):
            Path(stale).unlink(missing_ok=True)  # type: ignore[arg-type]
        return {"found": False, "error": str(err)}
    return {"found": doc["found"], "length_m": doc["length_m"], "warnings": doc["warnings"]}
