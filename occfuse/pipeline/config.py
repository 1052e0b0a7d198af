"""A pipeline file: inputs, stages with their parameters, and the matrix of situations x methods."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occfuse.config import load_yaml, parse_section
from occfuse.errors import ConfigError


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
