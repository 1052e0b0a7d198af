"""The fusion methods of the paper's Table I (and occfuse's own), and the ``fuse`` stage.

A *method* says which source grids to build from a log and which grid-level rule of
:mod:`occfuse.core.fusion` combines them. :data:`METHODS` is the one table: its keys are the
CLI's ``--method`` choices and the config's ``fusion.method`` values.

=========================  =====================================  ===========================
method                     source grids (from a log)              combined by
=========================  =====================================  ===========================
``one-grid``               one grid of all sensors (III-A)        nothing: it is the result
``one-grid-filtered``      the same, sonar filtered by the laser  nothing
``two-grid``               one grid per sensor                    eq. 18-19 (III-B)
``two-grid-acc``           one grid per sensor                    eq. 20-21 (III-C)
``two-grid-filtered``      per sensor, sonar filtered by laser    eq. 18-19
``two-grid-filtered-acc``  per sensor, sonar filtered by laser    eq. 20-21
``occfuse-evidence``       per sensor, sonar filtered by laser    evidence-aware rule
                           (when the laser is one of them)
=========================  =====================================  ===========================

Per-sensor grids are ordered from the least to the most accurate sensor, :data:`ACCURACY_ORDER`
(sonar, camera, laser), which is the order the -acc and evidence rules need; ``two-grid`` does
not depend on it. With grid files instead of a log, the files are used in the order given (GRID1
the least accurate); the ``*-filtered`` methods then check that the sonar grid was built with
filtration, and the ``one-grid`` methods need the log.

Grids of different specs are put on one spec before fusing: the union of their extents on the
first grid's cell lattice, padded with unknown (:func:`common_spec`). Specs whose cells do not
line up (another resolution, an origin off the lattice) are an error naming both.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from occfuse import __version__
from occfuse.core.fusion import (
    DEFAULT_ACC,
    DEFAULT_EVIDENCE_THRESHOLD,
    DEFAULT_THRESHOLD,
    FUSION_RULES,
    check_acc,
    check_threshold,
)
from occfuse.core.grid import Grid, GridSpec, align_to
from occfuse.errors import GridError, UsageError

if TYPE_CHECKING:
    from occfuse.build import BuildConfig

log = logging.getLogger(__name__)

PathLike = str | os.PathLike[str]

ACCURACY_ORDER = ("sonar", "camera", "laser")
"""The sensors from the least to the most accurate: the order of per-sensor source grids."""

MAX_FUSED_CELLS = 400_000_000  # as build-grid's largest grid
_ALIGN_HINT = (
    "rebuild the grids on a common spec: build-grid with the same grid.resolution, and "
    "grid.origin a whole number of cells apart (-c CONFIG), or fuse straight from the log"
)


@dataclass(frozen=True)
class FusionMethod:
    """One row of Table I: what to build from a log and how to combine it.

    Parameters
    ----------
    name
        The method's name (CLI, config, docs, provenance).
    rule
        The :data:`~occfuse.core.fusion.FUSION_RULES` entry combining the per-sensor grids, or
        ``None``: all sensors go into one grid, which is the result.
    filter_sonar
        Build the sonar's grid with laser filtration: ``True``, ``False``, or ``None`` for "when
        the laser is one of the sensors".
    params
        The rule parameters the method uses (recorded in the output's provenance).
    summary
        One line for ``--help`` and the docs.
    """

    name: str
    rule: str | None
    filter_sonar: bool | None
    params: tuple[str, ...]
    summary: str

    def filters(self, sensors: Sequence[str]) -> bool:
        """Whether the sonar is filtered by the laser for these sensors."""
        if self.filter_sonar is None:
            return "sonar" in sensors and "laser" in sensors
        return self.filter_sonar


def _method(name: str, rule: str | None, filter_sonar: bool | None, summary: str) -> FusionMethod:
    params = {
        None: (),
        "two-grid": ("threshold",),
        "two-grid-acc": ("threshold", "acc"),
        "occfuse-evidence": ("threshold", "acc", "evidence_threshold"),
    }[rule]
    return FusionMethod(name, rule, filter_sonar, params, summary)


METHODS: dict[str, FusionMethod] = {
    m.name: m
    for m in (
        _method("one-grid", None, False, "all sensors into one grid (III-A)"),
        _method("one-grid-filtered", None, True, "one grid, sonar filtered by the laser (III-A)"),
        _method("two-grid", "two-grid", False, "a grid per sensor; eq. 18, Bayes eq. 19 (III-B)"),
        _method(
            "two-grid-acc",
            "two-grid-acc",
            False,
            "a grid per sensor; different accuracy, eq. 20-21 (III-C)",
        ),
        _method("two-grid-filtered", "two-grid", True, "two-grid, sonar filtered by the laser"),
        _method(
            "two-grid-filtered-acc",
            "two-grid-acc",
            True,
            "two-grid-acc, sonar filtered by the laser",
        ),
        _method(
            "occfuse-evidence",
            "occfuse-evidence",
            None,
            "ours: each sensor clears only what it can see",
        ),
    )
}
"""Fusion methods by name; the keys are the CLI's and the config's choices."""


@dataclass(frozen=True)
class FusionSection:
    """The config file's ``fusion`` section; command-line options override it."""

    method: str | None = None
    threshold: float = DEFAULT_THRESHOLD
    acc: int = DEFAULT_ACC
    evidence_threshold: float = DEFAULT_EVIDENCE_THRESHOLD

    def __post_init__(self) -> None:
        if self.method is not None and self.method not in METHODS:
            raise ValueError(f"method {self.method!r} is not one of {', '.join(METHODS)}")
        for name in ("threshold", "evidence_threshold"):
            if not 0.5 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in (0.5, 1]")
        if self.acc < 0:
            raise ValueError("acc must be >= 0 (cells)")


@dataclass
class FuseResult:
    """The fused grid, its source grids by name (aligned to it) and the sources' health."""

    grid: Grid
    sources: dict[str, Grid]
    health: dict[str, dict[str, Any]] = field(default_factory=dict)


# --- choosing ---------------------------------------------------------------------------------


def get_method(name: str | None) -> FusionMethod:
    """The method called ``name``, or a :class:`UsageError` listing the known ones."""
    if name is None:
        raise UsageError(
            "no fusion method given",
            hint=f"pass --method (or fusion.method in the config): {', '.join(METHODS)}",
        )
    try:
        return METHODS[name]
    except KeyError:
        raise UsageError(
            f"unknown fusion method {name!r}", hint=f"use one of {', '.join(METHODS)}"
        ) from None


def rule_params(method: FusionMethod, section: FusionSection) -> dict[str, Any]:
    """The parameters ``method`` uses, from ``section``, checked."""
    check_threshold(section.threshold)
    check_threshold(section.evidence_threshold)
    check_acc(section.acc)
    return {name: getattr(section, name) for name in method.params}


def parse_sensors(text: str | Sequence[str]) -> tuple[str, ...]:
    """``"sonar,laser"`` (or a list) as sensors sorted by :data:`ACCURACY_ORDER`.

    Raises
    ------
    UsageError
        An unknown or repeated sensor, or fewer than two.
    """
    items = text.split(",") if isinstance(text, str) else list(text)
    names = [s.strip().lower() for s in items if s.strip()]
    unknown = [s for s in names if s not in ACCURACY_ORDER]
    if unknown:
        raise UsageError(
            f"unknown sensor {unknown[0]!r}",
            hint=f"use a comma-separated list of {', '.join(ACCURACY_ORDER)}",
        )
    if len(set(names)) != len(names):
        raise UsageError(f"a sensor is named twice in {','.join(names)}")
    if len(names) < 2:
        raise UsageError(
            f"fusion needs at least two sensors, got {','.join(names) or 'none'}",
            hint="for one sensor use occfuse build-grid",
        )
    return tuple(s for s in ACCURACY_ORDER if s in names)


@dataclass(frozen=True)
class Source:
    """One grid to build from a log: these sensors in one grid, the sonar filtered or not."""

    sensors: tuple[str, ...]
    filter_sonar: bool

    @property
    def name(self) -> str:
        """``laser``, ``sonar-filtered``, ``sonar+laser``, …: the layer's name."""
        return "+".join(self.sensors) + ("-filtered" if self.filter_sonar else "")


def sources_for(method: FusionMethod, sensors: Sequence[str]) -> list[Source]:
    """The grids ``method`` builds from a log with ``sensors``, least accurate first.

    Raises
    ------
    UsageError
        Filtration without both sonar and laser.
    """
    sensors = parse_sensors(sensors)
    filt = method.filters(sensors)
    if filt and not ("sonar" in sensors and "laser" in sensors):
        raise UsageError(
            f"method {method.name} filters the sonar by the laser, which needs "
            f"both; got --sensors {','.join(sensors)}",
            hint="add sonar and laser to --sensors, or use the unfiltered method",
        )
    if method.rule is None:
        return [Source(sensors, filt)]
    return [Source((s,), filt and s == "sonar") for s in sensors]


# --- alignment --------------------------------------------------------------------------------


def common_spec(grids: Sequence[Grid], names: Sequence[str]) -> GridSpec:
    """The union of the grids' extents on the first grid's cell lattice.

    Raises
    ------
    GridError
        A grid's cells do not line up with the first grid's (resolution or origin), or the
        frames differ; the message names both grids and their specs.
    """
    first = grids[0]
    rows0, cols0 = first.spec.shape
    lo_r, lo_c, hi_r, hi_c = 0, 0, rows0, cols0
    for grid, name in zip(grids[1:], names[1:], strict=True):
        if grid.frame_id != first.frame_id:
            raise GridError(
                f"frame {grid.frame_id!r} differs from {names[0]}'s {first.frame_id!r}",
                name,
                "build both grids in the same frame",
            )
        if not first.spec.aligned_with(grid.spec):
            raise GridError(
                f"{grid.spec} does not line up with {names[0]}'s {first.spec}", name, _ALIGN_HINT
            )
        dr, dc = first.spec.cell_offset(grid.spec)
        lo_r, lo_c = min(lo_r, dr), min(lo_c, dc)
        hi_r, hi_c = max(hi_r, dr + grid.spec.shape[0]), max(hi_c, dc + grid.spec.shape[1])
        if (hi_r - lo_r) * (hi_c - lo_c) > MAX_FUSED_CELLS:  # far apart: padding would not fit
            raise GridError(
                f"{grid.spec} lies so far from {names[0]}'s {first.spec} that "
                f"together they span {hi_r - lo_r}x{hi_c - lo_c} cells",
                name,
                "check the grids' origins: are they of the same map?",
            )
    ox, oy = first.spec.origin_m
    res = first.spec.resolution_m
    return GridSpec((ox + lo_c * res, oy + lo_r * res), res, (hi_r - lo_r, hi_c - lo_c))


# --- fusing -----------------------------------------------------------------------------------


def fuse_grids(
    grids: Sequence[Grid], names: Sequence[str], rule: str, params: dict[str, Any]
) -> tuple[Grid, dict[str, Grid]]:
    """``grids`` aligned on :func:`common_spec` and combined by ``rule``.

    Returns the fused grid (without meta) and the aligned sources by name.
    """
    spec = common_spec(grids, names)
    aligned = [g if g.spec == spec else align_to(g, spec) for g in grids]
    occupancy = FUSION_RULES[rule]([g.occupancy for g in aligned], **params)
    return Grid(occupancy, spec, grids[0].frame_id), dict(zip(names, aligned, strict=True))


def _check_grid_inputs(method: FusionMethod, grids: Sequence[Grid], names: Sequence[str]) -> None:
    """Refuse what grid files cannot give: one-grid methods, unfiltered sonar for -filtered."""
    if method.rule is None:
        raise UsageError(
            f"method {method.name} builds one grid from a log, not from grids",
            hint=f"run occfuse fuse LOG --sensors sonar,laser --method {method.name}",
        )
    if len(grids) < 2:
        raise UsageError(f"fusion needs at least two grids, got {len(grids)}")
    for grid, name in zip(grids, names, strict=True):
        sensors = grid.meta.get("sensors") or []
        filtered = grid.meta.get("filter_sonar_with_laser")
        if method.filter_sonar and "sonar" in sensors and filtered is False:
            raise UsageError(
                f"method {method.name} needs a filtered sonar grid; this one was "
                "built without filtration",
                name,
                "rebuild it with build-grid --filter-sonar-with-laser",
            )
    order = [
        next(
            (ACCURACY_ORDER.index(s) for s in g.meta.get("sensors") or [] if s in ACCURACY_ORDER),
            None,
        )
        for g in grids
    ]
    known = [o for o in order if o is not None]
    if method.rule != "two-grid" and known != sorted(known):
        log.warning(
            "%s: the grids are not ordered from the least to the most accurate sensor "
            "(%s); %s uses them in the order given",
            names[0],
            " ".join(names),
            method.name,
        )


def _unique(names: Sequence[str]) -> list[str]:
    """``names`` with repeats numbered (``a.npz``, ``a.npz#2``), so each layer keeps its own."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return out


def _provenance(
    method: FusionMethod,
    params: dict[str, Any],
    spec: GridSpec,
    inputs: list[dict[str, Any]],
    extra: dict[str, Any],
) -> dict[str, Any]:
    """The fused grid's meta: method, rule, parameters, inputs with hashes, spec."""
    x, y = spec.origin_m
    return {
        "occfuse_version": __version__,
        "stage": "fuse",
        "method": method.name,
        "rule": method.rule,
        "params": params,
        "order": "least to most accurate",
        "spec": {"origin": [x, y], "resolution": spec.resolution_m, "shape": list(spec.shape)},
        "inputs": inputs,
        **extra,
    }


def fuse_grid_files(
    paths: Sequence[PathLike], method_name: str | None, section: FusionSection | None = None
) -> FuseResult:
    """Fuse grid files (GRID1 the least accurate) by a method of :data:`METHODS`."""
    from occfuse.build import file_sha256
    from occfuse.io.grids import load_grid

    section = section or FusionSection()
    method = get_method(method_name or section.method)
    params = rule_params(method, section)
    names = _unique([str(p) for p in paths])
    grids = [load_grid(p) for p in paths]
    _check_grid_inputs(method, grids, names)
    assert method.rule is not None
    grid, sources = fuse_grids(grids, names, method.rule, params)
    inputs = [
        {
            "path": str(p),
            "sha256": file_sha256(p),
            "sensors": g.meta.get("sensors"),
            "method": g.meta.get("method"),
        }
        for p, g in zip(paths, grids, strict=True)
    ]
    meta = _provenance(method, params, grid.spec, inputs, {})
    return FuseResult(Grid(grid.occupancy, grid.spec, grid.frame_id, meta), sources)


def fuse_log(
    log_path: PathLike,
    sensors: str | Sequence[str],
    method_name: str | None,
    config: BuildConfig | None = None,
    section: FusionSection | None = None,
    salvage: bool = False,
    progress: Callable[[float], None] | None = None,
    camera: PathLike | None = None,
    profile: PathLike | str = "gaussian",
) -> FuseResult:
    """Build the source grids ``method`` needs from a log and fuse them (a Table I row).

    The grids are built by :func:`occfuse.build.build_grid` with the same models and config as
    ``build-grid``; the camera's with ``camera`` (``camera.yaml`` or a ``*.truth.yaml``) and
    ``profile`` (``gaussian`` or a ``profile.npz``).
    """
    from occfuse.build import BuildConfig, build_grid, file_sha256
    from occfuse.config import to_dict

    config = config or BuildConfig()
    section = section or FusionSection()
    method = get_method(method_name or section.method)
    params = rule_params(method, section)
    sources = sources_for(method, sensors)
    uses_camera = any("camera" in src.sensors for src in sources)
    if uses_camera and camera is None:
        raise UsageError(
            "--sensors camera needs --camera CAMERA.yaml",
            log_path,
            "make one with occfuse calibrate, or give the log's *.truth.yaml",
        )
    built, health = [], {}
    for i, src in enumerate(sources):
        step = None if progress is None else _sub_progress(progress, i, len(sources))
        if "camera" in src.sensors:
            result = build_grid(
                log_path,
                src.sensors,
                config,
                src.filter_sonar,
                salvage,
                step,
                camera=camera,
                profile=profile,
            )
        else:
            result = build_grid(log_path, src.sensors, config, src.filter_sonar, salvage, step)
        built.append(result.grid)
        health[src.name] = {k: v.as_dict() for k, v in result.health.items()}
    names = [src.name for src in sources]
    if method.rule is None:
        grid, by_name = built[0], {names[0]: built[0]}
    else:
        grid, by_name = fuse_grids(built, names, method.rule, params)
    inputs = [{"path": str(log_path), "sha256": file_sha256(log_path)}]
    if uses_camera:
        assert camera is not None
        inputs.append({"path": str(camera), "sha256": file_sha256(camera), "role": "camera"})
        if Path(profile).is_file():
            inputs.append({"path": str(profile), "sha256": file_sha256(profile), "role": "profile"})
    extra = {
        "sensors": list(parse_sensors(sensors)),
        "sources": [
            {"name": s.name, "sensors": list(s.sensors), "filter_sonar_with_laser": s.filter_sonar}
            for s in sources
        ],
        "config": {**to_dict(config), "fusion": to_dict(section)},
        "health": health,
    }
    meta = _provenance(method, params, grid.spec, inputs, extra)
    return FuseResult(Grid(grid.occupancy, grid.spec, grid.frame_id, meta), by_name, health)


def _sub_progress(progress: Callable[[float], None], i: int, n: int) -> Callable[[float], None]:
    """Progress of step ``i`` of ``n`` mapped onto the whole run's [0, 1]."""
    return lambda done: progress((i + done) / n)


# --- the stage: files in, files out ------------------------------------------------------------


def is_log(path: PathLike) -> bool:
    """Whether ``path`` names a log (an ``.mcap`` file or a rosbag2 folder), not a grid."""
    p = Path(path)
    return p.suffix.lower() == ".mcap" or (p.is_dir() and (p / "metadata.yaml").is_file())


def load_fuse_config(path: PathLike | None) -> tuple[BuildConfig, FusionSection]:
    """The build sections and the ``fusion`` section of a config file (defaults without one)."""
    from occfuse.build import BuildConfig
    from occfuse.config import load_yaml, parse_section

    if path is None:
        return BuildConfig(), FusionSection()
    data = dict(load_yaml(path))
    fusion = parse_section(FusionSection, data.pop("fusion", None), "fusion", str(path))
    return parse_section(BuildConfig, data, "", str(path)), fusion


def _override(section: FusionSection, **given: Any) -> FusionSection:
    """``section`` with the command line's values that were given (not None)."""
    values = {k: v for k, v in given.items() if v is not None}
    try:
        return dataclasses.replace(section, **values)
    except ValueError as err:
        raise UsageError(f"fusion parameters: {err}") from err


def fuse_to_files(
    inputs: Sequence[PathLike],
    output: PathLike,
    method: str | None = None,
    sensors: str | Sequence[str] | None = None,
    threshold: float | None = None,
    acc: int | None = None,
    evidence_threshold: float | None = None,
    config_path: PathLike | None = None,
    layers: bool = False,
    png: PathLike | None = None,
    map_yaml: PathLike | None = None,
    mcap_out: PathLike | None = None,
    salvage: bool = False,
    overwrite: bool = False,
    progress: Callable[[float], None] | None = None,
    camera: PathLike | None = None,
    profile: PathLike | str | None = None,
) -> FuseResult:
    """``occfuse fuse``: grid files or one log in, the fused grid (and viewing formats) out.

    A single input that :func:`is_log` is a log, fused by :func:`fuse_log` with ``sensors``;
    otherwise the inputs are grid files fused by :func:`fuse_grid_files`. Outputs are checked
    before any work and written atomically; with ``layers`` the ``.npz`` also holds every
    source grid (keys ``layers``, ``layer_names``).
    """
    from occfuse.io.atomic import check_outputs
    from occfuse.stages import grid_output_paths

    if layers and Path(output).suffix.lower() != ".npz":
        raise UsageError("--layers needs an .npz output", output, "write -o FUSED.npz")
    check_outputs(grid_output_paths(output, png, map_yaml, mcap_out), overwrite)
    config, section = load_fuse_config(config_path)
    section = _override(
        section, method=method, threshold=threshold, acc=acc, evidence_threshold=evidence_threshold
    )
    if len(inputs) == 1 and is_log(inputs[0]):
        if sensors is None:
            raise UsageError(
                "fusing a log needs --sensors", inputs[0], "e.g. --sensors sonar,laser"
            )
        result = fuse_log(
            inputs[0],
            sensors,
            None,
            config,
            section,
            salvage,
            progress,
            camera,
            "gaussian" if profile is None else profile,
        )
    else:
        logs = [p for p in inputs if is_log(p)]
        if logs:
            raise UsageError(
                "a log can only be fused on its own", logs[0], "give one LOG, or only grid files"
            )
        if sensors is not None or camera is not None or profile is not None:
            raise UsageError(
                "--sensors, --camera and --profile are for a LOG; grid files "
                "carry their own sensors"
            )
        result = fuse_grid_files(inputs, None, section)
    write_fused(result, output, layers, png, map_yaml, mcap_out, overwrite)
    return result


def write_fused(
    result: FuseResult,
    output: PathLike,
    layers: bool = False,
    png: PathLike | None = None,
    map_yaml: PathLike | None = None,
    mcap_out: PathLike | None = None,
    overwrite: bool = False,
) -> None:
    """Write the fused grid, with its source grids as layers in the ``.npz`` if asked."""
    from occfuse.io.grid_mcap import save_grid_mcap
    from occfuse.io.grids import save_grid
    from occfuse.stages import write_grid_outputs

    if not layers:
        write_grid_outputs(result.grid, output, png, map_yaml, mcap_out, overwrite)
        return
    names = list(result.sources)
    grid = result.grid
    meta = {**grid.meta, "layers": names}
    _save_npz_with_layers(
        Grid(grid.occupancy, grid.spec, grid.frame_id, meta),
        [result.sources[n] for n in names],
        names,
        output,
        overwrite,
    )
    for extra in (png, map_yaml):
        if extra is not None:
            save_grid(result.grid, extra, overwrite)
    if mcap_out is not None:
        save_grid_mcap(result.grid, mcap_out, overwrite)


def _save_npz_with_layers(
    grid: Grid, layers: Sequence[Grid], names: Sequence[str], path: PathLike, overwrite: bool
) -> None:
    """The grid's ``.npz`` plus ``layers`` (k, rows, cols) float32 and ``layer_names`` (k,).

    ``load_grid`` reads only the standard keys, so the file stays an ordinary grid.
    """
    import numpy as np

    from occfuse.io.grids import save_npz

    layers_arr = np.stack([g.occupancy for g in layers]).astype(np.float32)
    save_npz(
        grid,
        path,
        overwrite,
        {"layers": layers_arr, "layer_names": np.array(list(names), dtype=str)},
    )
