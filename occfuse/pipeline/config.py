"""A pipeline file: inputs, stages with their parameters, and the matrix of situations x methods."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occfuse.config import load_yaml, parse_section
from occfuse.errors import ConfigError, short_repr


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
    path: str = "gradient"  # along the potential's gradient, or "cells" (8-neighbour steps)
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


MAX_NAME_BYTES = 100
"""The longest situation, method label or pipeline name: each becomes a folder name, and the
report adds ``montage_``/``potential_`` and ``.png``, and a temporary name more, to stay within
the file system's 255 bytes."""

_NAME_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def load_pipeline(path: str | os.PathLike[str]) -> tuple[Pipeline, Path]:
    """Load and validate a pipeline file; return it and the folder its paths are relative to.

    Everything a job would check is checked here, before any job starts: names (each becomes a
    folder, see :func:`folder_name`), methods, sensors, numbers and input files.

    Raises
    ------
    ConfigError
        Unknown keys, wrong types, a matrix naming a situation that is not declared, a name
        that cannot be a folder or that clashes with another, a bad value, a missing input
        file: each naming the key.
    """
    p = Path(path)
    pipe = parse_section(Pipeline, _stage_keys(load_yaml(p)), "", str(p))
    base = p.resolve().parent
    known = pipe.inputs.situations
    folder_name(pipe.name, "name", p)
    if not pipe.matrix.situations:
        raise ConfigError("matrix.situations: empty", p, "name at least one situation")
    if not pipe.matrix.methods:
        raise ConfigError("matrix.methods: empty", p, "give at least one method")
    seen: dict[str, int] = {}
    for i, name in enumerate(pipe.matrix.situations):
        if name not in known:
            raise ConfigError(
                f"matrix.situations[{i}]: {short_repr(name)} is not declared in inputs.situations",
                p,
                f"declared: {short_repr(', '.join(known), 200)}",
            )
        if name in seen:
            raise ConfigError(
                f"matrix.situations[{i}]: {short_repr(name)} is listed twice "
                f"(also matrix.situations[{seen[name]}])",
                p,
                "list each situation once",
            )
        seen[name] = i
    _unique_folders([(_situation_key(n), n) for n in known], p)
    labels = [m.label for m in pipe.matrix.methods]
    dupes = {x for x in labels if labels.count(x) > 1}
    if dupes:
        raise ConfigError(f"matrix.methods: label {short_repr(sorted(dupes)[0])} used twice", p)
    _unique_folders([(f"matrix.methods[{i}].label", m) for i, m in enumerate(labels)], p)
    for i, method in enumerate(pipe.matrix.methods):
        _check_method(method, f"matrix.methods[{i}]", pipe, p)
    _check_stages(pipe.stages, p)
    for name, sit in known.items():
        for key in ("log", "pattern"):
            value = getattr(sit, key)
            if value is not None and not _exists(base / value):
                raise ConfigError(
                    f"{_situation_key(name)}.{key}: no such file {short_repr(value, 200)}",
                    p,
                    "paths are relative to the pipeline file",
                )
    cal = pipe.inputs.calibration
    for key in ("camera", "profile", "distortion_pattern", "ground_log", "profile_log"):
        value = getattr(cal, key)
        if value is None or (key == "profile" and value == "gaussian"):
            continue
        if not _exists(base / value):
            raise ConfigError(
                f"inputs.calibration.{key}: no such file {short_repr(value, 200)}",
                p,
                "paths are relative to the pipeline file",
            )
    for name in pipe.matrix.situations:
        sit = known[name]
        key = _situation_key(name)
        for end in ("start", "goal"):
            if getattr(sit, end) is None:
                raise ConfigError(
                    f"{key}.{end}: missing", p, f"add {end}: [x, y] (metres) to the situation"
                )
    return pipe, base


def _situation_key(name: str) -> str:
    """The key path of a situation, for messages: ``inputs.situations.NAME``, or with the name
    quoted when it is not a plain word."""
    if re.fullmatch(r"[A-Za-z0-9_-]+", name):
        return f"inputs.situations.{name}"
    return f"inputs.situations[{short_repr(name)}]"


def folder_name(name: str, key: str, source: Any = None) -> str:
    """The folder a pipeline name becomes (:func:`slug`), by the one rule for names.

    Raises
    ------
    ConfigError
        ``name`` is empty, ``.`` or ``..``, holds a path separator or a control character, is
        longer than :data:`MAX_NAME_BYTES`, or sanitises to nothing usable.
    """
    hint = "use letters, digits, '.', '_' and '-'"
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{key}: a name must be a non-empty string", source, hint)
    if "/" in name or "\\" in name:
        raise ConfigError(f"{key}: {short_repr(name)} holds a path separator", source, hint)
    if name in (".", ".."):
        raise ConfigError(f"{key}: {name!r} cannot be a folder name", source, hint)
    if _NAME_CONTROL.search(name):
        raise ConfigError(f"{key}: {short_repr(name)} holds a control character", source, hint)
    if len(name.encode("utf-8", "surrogatepass")) > MAX_NAME_BYTES:
        raise ConfigError(
            f"{key}: {short_repr(name)} is longer than {MAX_NAME_BYTES} bytes", source, hint
        )
    folder = slug(name)
    if folder in (".", ".."):
        raise ConfigError(f"{key}: {short_repr(name)} becomes the folder {folder!r}", source, hint)
    return folder


def _unique_folders(names: list[tuple[str, str]], source: Any) -> None:
    """Every name is a valid folder name, and no two become the same folder (case folded, for
    file systems that ignore case)."""
    folders: dict[str, tuple[str, str]] = {}
    for key, name in names:
        folder = folder_name(name, key, source).casefold()
        if folder in folders:
            other_key, other = folders[folder]
            raise ConfigError(
                f"{key}: {short_repr(name)} and {other_key}: {short_repr(other)} become the same "
                f"folder {slug(name)!r}",
                source,
                "rename one of them",
            )
        folders[folder] = (key, name)


def _check_method(method: Method, key: str, pipe: Pipeline, source: Any) -> None:
    """A method's fusion method, sensors and camera inputs."""
    from occfuse.core.fusion.methods import METHODS
    from occfuse.stages.build_config import SENSORS

    if method.method not in METHODS:
        raise ConfigError(
            f"{key}.method: {short_repr(method.method)} is not a fusion method",
            source,
            f"use one of {', '.join(METHODS)}",
        )
    if not method.sensors:
        raise ConfigError(
            f"{key}.sensors: empty", source, f"name one or more of {', '.join(SENSORS)}"
        )
    for j, sensor in enumerate(method.sensors):
        if sensor not in SENSORS:
            raise ConfigError(
                f"{key}.sensors[{j}]: {short_repr(sensor)} is not a sensor",
                source,
                f"use {', '.join(SENSORS)}",
            )
    if len(set(method.sensors)) != len(method.sensors):
        raise ConfigError(f"{key}.sensors: a sensor is named twice", source, "name each once")
    cal = pipe.inputs.calibration
    if "camera" in method.sensors and cal.camera is None and cal.distortion_pattern is None:
        raise ConfigError(
            f"{key}.sensors: the camera needs a camera file",
            source,
            "give inputs.calibration.camera (or calibrate from logs)",
        )


def _check_stages(stages: Stages, source: Any) -> None:
    """The stages' numbers and choices, and the build config, as the jobs would check them."""
    from occfuse.core.fusion.methods import FusionSection
    from occfuse.core.planning import PATHS, SOLVERS
    from occfuse.stages.build_config import BuildConfig

    def need(ok: bool, key: str, what: str, hint: str) -> None:
        if not ok:
            raise ConfigError(f"stages.{key}: {what}", source, hint)

    b, f, pl, ev = stages.build_grid, stages.fuse, stages.plan, stages.evaluate
    need(
        b.resolution > 0,
        "build-grid.resolution",
        f"{b.resolution} is not > 0",
        "give metres per cell, e.g. 0.05",
    )
    conf = dict(b.config)
    grid = conf.get("grid")
    conf["grid"] = {"resolution": b.resolution, **(grid if isinstance(grid, dict) else {})}
    if grid is not None and not isinstance(grid, dict):
        conf["grid"] = grid
    parse_section(BuildConfig, conf, "stages.build-grid.config", source)
    given = {k: v for k, v in (("threshold", f.threshold), ("acc", f.acc)) if v is not None}
    try:
        FusionSection(**given)  # type: ignore[arg-type]
    except (ValueError, TypeError) as err:
        raise ConfigError(f"stages.fuse: {err}", source, "see occfuse fuse --help") from err
    need(pl.robot_radius >= 0, "plan.robot_radius", f"{pl.robot_radius} is not >= 0", "give metres")
    need(
        pl.safe_distance >= 0,
        "plan.safe_distance",
        f"{pl.safe_distance} is not >= 0",
        "give metres",
    )
    need(
        pl.solver in SOLVERS,
        "plan.solver",
        f"{short_repr(pl.solver)} is not a solver",
        f"use one of {', '.join(SOLVERS)}",
    )
    need(
        pl.path in PATHS,
        "plan.path",
        f"{short_repr(pl.path)} is not a kind of path",
        f"use one of {', '.join(PATHS)}",
    )
    need(
        ev.robot_radius >= 0,
        "evaluate.robot_radius",
        f"{ev.robot_radius} is not >= 0",
        "give metres",
    )
    need(
        ev.cell_size > 0,
        "evaluate.cell_size",
        f"{ev.cell_size} is not > 0",
        "give metres, e.g. 0.1",
    )
    need(ev.tolerance >= 0, "evaluate.tolerance", f"{ev.tolerance} is not >= 0", "give cells")


def _exists(path: Path) -> bool:
    """Whether ``path`` exists; a name too long or with a NUL in it is no file, not an error."""
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def slug(text: str) -> str:
    """A file-system-safe name for a label."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "job"
