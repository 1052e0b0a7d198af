"""``occfuse run``: a YAML pipeline of stages over a matrix of situations and methods.

A pipeline file declares its inputs (logs, pattern grids, calibration), the stages with their
parameters (build-grid, fuse, plan, evaluate; calibrate when the camera is calibrated from
logs), and a matrix of situations x methods. Each (situation, method) pair is a *job*: it builds
the method's grid from the situation's log, plans a path on it and evaluates path and grid
against the situation's pattern grid, writing its outputs and a ``manifest.json`` (effective
config, input hashes, occfuse version, time per stage) under ``OUT/jobs/<situation>/<method>/``.

A job whose inputs, parameters and code (:func:`code_identity`) are unchanged (same content
hash) is skipped, so an interrupted batch resumes where it stopped and changing one parameter
re-runs only the jobs it touches. Jobs run in this process, in ``-j N`` worker processes, or on
a Dask cluster. A failing job is reported and does not stop the others. The report
(``table.md``, ``table.csv`` and figures) is written from every job's ``metrics.json``.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import logging
import os
import re
import signal
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occfuse import __version__
from occfuse.config import load_yaml, parse_section, to_dict
from occfuse.errors import ConfigError, OccfuseError, UsageError
from occfuse.io import jsonout

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Situation:
    """One column of the table: a log, its pattern grid, and the planning task on it."""

    log: str
    pattern: str | None = None
    start: tuple[float, float] | None = None
    goal: tuple[float, float] | None = None
    label: str | None = None


@dataclass(frozen=True)
class Method:
    """One row of the table: which sensors, combined by which fusion method."""

    label: str
    sensors: tuple[str, ...]
    method: str = "one-grid"


@dataclass(frozen=True)
class Calibration:
    """Camera calibration: files, or logs to calibrate from (then the calibrate stage runs)."""

    camera: str | None = None  # camera.yaml, or a *.truth.yaml of the simulator
    profile: str = "gaussian"  # profile.npz, or "gaussian"
    distortion_pattern: str | None = None  # calibrate distortion from this image
    ground_log: str | None = None  # calibrate ground from this log
    profile_log: str | None = None  # calibrate profile from this log


@dataclass(frozen=True)
class Inputs:
    """The pipeline's inputs; paths are relative to the pipeline file."""

    situations: dict[str, Situation]
    calibration: Calibration = field(default_factory=Calibration)


@dataclass(frozen=True)
class BuildStage:
    """build-grid parameters: ``resolution`` and a build config (the keys of ``build-grid -c``)."""

    resolution: float = 0.1
    config: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class FuseStage:
    """fuse parameters (None: the method's defaults)."""

    threshold: float | None = None
    acc: int | None = None


@dataclass(frozen=True)
class PlanStage:
    """plan parameters: the robot and the solver."""

    robot_radius: float = 0.2
    safe_distance: float = 0.3
    solver: str = "exact"
    unknown_is_obstacle: bool = True


@dataclass(frozen=True)
class EvaluateStage:
    """evaluate parameters: the robot radius for ``collision`` and the reporting cell size."""

    robot_radius: float = 0.2
    cell_size: float = 0.1  # safety is reported in cells of this size (the paper's 10 cm)
    tolerance: int = 1  # cells, for the grid-quality F1


@dataclass(frozen=True)
class Stages:
    """Parameters of each stage."""

    build_grid: BuildStage = field(default_factory=BuildStage)
    fuse: FuseStage = field(default_factory=FuseStage)
    plan: PlanStage = field(default_factory=PlanStage)
    evaluate: EvaluateStage = field(default_factory=EvaluateStage)


@dataclass(frozen=True)
class Matrix:
    """The jobs: every situation named here x every method."""

    situations: tuple[str, ...]
    methods: tuple[Method, ...]


@dataclass(frozen=True)
class Pipeline:
    """A whole pipeline file."""

    inputs: Inputs
    matrix: Matrix
    name: str = "pipeline"
    stages: Stages = field(default_factory=Stages)
    output: str | None = None  # default OUT, relative to the file


def _stage_keys(data: dict[str, Any]) -> dict[str, Any]:
    """YAML stage names use dashes (``build-grid``); fields use underscores."""
    stages = data.get("stages")
    if isinstance(stages, dict):
        data = dict(data)
        data["stages"] = {str(k).replace("-", "_"): v for k, v in stages.items()}
    return data


def load_pipeline(path: str | os.PathLike[str]) -> tuple[Pipeline, Path]:
    """Load and validate a pipeline file; return it and the folder its paths are relative to.

    Raises
    ------
    ConfigError
        Unknown keys, wrong types, a matrix naming a situation that is not declared, a missing
        input file: each naming the key.
    """
    p = Path(path)
    pipe = parse_section(Pipeline, _stage_keys(load_yaml(p)), "", str(p))
    base = p.resolve().parent
    known = pipe.inputs.situations
    for i, name in enumerate(pipe.matrix.situations):
        if name not in known:
            raise ConfigError(
                f"matrix.situations[{i}]: {name!r} is not declared in inputs.situations",
                p,
                f"declared: {', '.join(known)}",
            )
    labels = [m.label for m in pipe.matrix.methods]
    dupes = {x for x in labels if labels.count(x) > 1}
    if dupes:
        raise ConfigError(f"matrix.methods: label {sorted(dupes)[0]!r} used twice", p)
    for name, sit in known.items():
        for key in ("log", "pattern"):
            value = getattr(sit, key)
            if value is not None and not _exists(base / value):
                raise ConfigError(f"inputs.situations.{name}.{key}: no such file {value}", p)
    return pipe, base


def _exists(path: Path) -> bool:
    """Whether ``path`` exists; a name too long or with a NUL in it is no file, not an error."""
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def slug(text: str) -> str:
    """A file-system-safe name for a label."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "job"


_HASHES: dict[tuple[str, int, int], str] = {}


@functools.cache
def code_identity() -> str:
    """occfuse's version and a hash of its own source files, for job keys and manifests.

    A job (or cached grid, or calibration) made by other code, an upgrade or a local edit, runs
    again rather than being reused: numbers in a table all come from the code that printed it.
    """
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for source in sorted(root.rglob("*.py")):
        digest.update(source.relative_to(root).as_posix().encode() + b"\0")
        digest.update(source.read_bytes())
    return f"{__version__}+{digest.hexdigest()[:12]}"


def input_hash(path: Path) -> str:
    """SHA-256 of a file or folder, cached by path, size and modification time."""
    from occfuse.build import file_sha256

    st = path.stat()
    key = (str(path.resolve()), st.st_size, int(st.st_mtime_ns))
    if key not in _HASHES:
        _HASHES[key] = file_sha256(path)
    return _HASHES[key]


@dataclass
class Job:
    """One (situation, method) pair, with everything a worker needs (plain data, picklable)."""

    situation: str
    method: dict[str, Any]
    params: dict[str, Any]
    inputs: dict[str, str]
    out_dir: str
    key: str = ""

    @property
    def name(self) -> str:
        """``situation/method``."""
        return f"{self.situation}/{self.method['label']}"


def make_jobs(
    pipe: Pipeline, base: Path, out: Path, calibration: dict[str, str] | None = None
) -> list[Job]:
    """Expand the matrix into jobs, each with its content hash."""
    jobs = []
    stages = to_dict(pipe.stages)
    for sname in pipe.matrix.situations:
        sit = pipe.inputs.situations[sname]
        files = {"log": str((base / sit.log).resolve())}
        if sit.pattern is not None:
            files["pattern"] = str((base / sit.pattern).resolve())
        files.update(calibration or {})
        for m in pipe.matrix.methods:
            params = {
                "stages": stages,
                "start": sit.start,
                "goal": sit.goal,
                "situation_label": sit.label or sname,
            }
            job = Job(
                sname, to_dict(m), params, files, str(out / "jobs" / slug(sname) / slug(m.label))
            )
            job.key = job_key(job)
            jobs.append(job)
    return jobs


def job_key(job: Job) -> str:
    """The content hash that decides whether a job must run again."""
    content = {
        "version": code_identity(),
        "situation": job.situation,
        "method": job.method,
        "params": job.params,
        "inputs": {
            k: input_hash(Path(v)) if Path(v).exists() else v for k, v in sorted(job.inputs.items())
        },
    }
    text = json.dumps(content, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def is_done(job: Job) -> bool:
    """Whether the job's manifest says it ran to completion with this very key."""
    manifest = Path(job.out_dir) / "manifest.json"
    try:
        data = json.loads(manifest.read_text())
    except (OSError, ValueError):
        return False
    return bool(
        data.get("key") == job.key
        and data.get("status") == "ok"
        and (Path(job.out_dir) / "metrics.json").exists()
    )


@dataclass
class JobOutcome:
    """What happened to a job."""

    name: str
    status: str  # ok, skipped, failed
    seconds: float = 0.0
    error: str | None = None


JobRunner = Callable[[Job], dict[str, Any]]


def execute(job: Job, runner: JobRunner) -> JobOutcome:
    """Run one job in this process: outputs, ``metrics.json`` and ``manifest.json``.

    Any error is caught and recorded (the manifest says ``failed``), so one bad job never stops
    the batch.
    """
    from occfuse.io.atomic import write_text_atomic

    out = Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    manifest: dict[str, Any] = {
        "key": job.key,
        "occfuse_version": __version__,
        "code": code_identity(),
        "job": job.name,
        "method": job.method,
        "effective_config": job.params,
        "inputs": {
            k: {"path": v, "sha256": input_hash(Path(v)) if Path(v).exists() else None}
            for k, v in job.inputs.items()
        },
    }
    try:
        result = runner(job)
        manifest["status"] = "ok"
        manifest["seconds_per_stage"] = result.pop("_timings", {})
        write_text_atomic(out / "metrics.json", jsonout.dumps(result, indent=2))
        error = None
    except Exception as err:  # noqa: BLE001 - a job's failure must not stop the batch
        manifest["status"] = "failed"
        error = str(err) if isinstance(err, OccfuseError) else f"{type(err).__name__}: {err}"
        manifest["error"] = error
        if not isinstance(err, OccfuseError):
            manifest["traceback"] = traceback.format_exc()
    manifest["seconds"] = round(time.perf_counter() - t0, 3)
    write_text_atomic(out / "manifest.json", jsonout.dumps(manifest, indent=2))
    return JobOutcome(job.name, manifest["status"], manifest["seconds"], error)


def _execute_default(job: Job) -> JobOutcome:
    from occfuse.pipeline_jobs import run_job

    return execute(job, run_job)


def run_jobs(
    jobs: Iterable[Job],
    workers: int = 1,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    runner: Callable[[Job], JobOutcome] = _execute_default,
    force: bool = False,
) -> list[JobOutcome]:
    """Run the jobs not already done (every job with ``force``); return every job's outcome."""
    jobs = list(jobs)
    outcomes: dict[str, JobOutcome] = {}
    todo = []
    for job in jobs:
        if not force and is_done(job):
            outcomes[job.name] = JobOutcome(job.name, "skipped")
        else:
            todo.append(job)
    done = len(outcomes)
    if progress is not None:
        progress(done, len(jobs))
    for outcome in _dispatch(todo, workers, scheduler, runner):
        outcomes[outcome.name] = outcome
        done += 1
        if progress is not None:
            progress(done, len(jobs))
        if outcome.status == "failed":
            log.debug("job %s failed: %s", outcome.name, outcome.error)
    return [outcomes[j.name] for j in jobs]


def _dispatch(
    todo: list[Job], workers: int, scheduler: str | None, runner: Callable[[Job], JobOutcome]
) -> Iterable[JobOutcome]:
    if not todo:
        return
    if scheduler is not None:
        yield from _dispatch_dask(todo, scheduler, runner)
        return
    if workers <= 1 or len(todo) == 1:
        for job in todo:
            yield runner(job)
        return
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # Only as many jobs in flight as workers: on an interrupt (Ctrl-C reaches the workers too)
    # the parent waits for the running jobs alone, not for a queue the pool has prefetched.
    queue = iter(todo)
    with ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint) as pool:
        running = {
            pool.submit(_interruptible, runner, job) for job in itertools.islice(queue, workers)
        }
        try:
            while running:
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    running.update(
                        pool.submit(_interruptible, runner, job)
                        for job in itertools.islice(queue, 1)
                    )
                    yield fut.result()
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def _ignore_sigint() -> None:
    """Pool workers ignore Ctrl-C while idle (multiprocessing would print a traceback)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _interruptible(runner: Callable[[Job], JobOutcome], job: Job) -> JobOutcome:
    """Run one job in a pool worker with Ctrl-C enabled: it stops the job, not the worker."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return runner(job)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _dispatch_dask(
    todo: list[Job], address: str, runner: Callable[[Job], JobOutcome]
) -> Iterable[JobOutcome]:
    try:
        from distributed import Client, as_completed
    except ImportError as err:
        raise UsageError(
            "--scheduler needs Dask distributed", hint="pip install 'occfuse[dask]'"
        ) from err
    try:
        client = Client(address, timeout=10)
    except (OSError, TimeoutError) as err:
        raise UsageError(
            f"cannot reach the Dask scheduler at {address}: {err}",
            hint="start one with `dask scheduler` and workers with `dask worker`",
        ) from err
    try:
        futures = client.map(runner, todo, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()
