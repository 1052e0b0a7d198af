"""``fuse``: grids, or a log's source grids, combined by a fusion method of Table I.

The methods and their source grids are the table of :mod:`occfuse.core.fusion.methods`; the
rules those of :mod:`occfuse.core.fusion.rules`. From a log every source grid is built once, in
one pass over the log (:func:`occfuse.stages.build_grid.build_sources`): the laser map that
filters the sonar is the laser's own source grid.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occfuse import __version__
from occfuse.config import load_yaml, parse_section, to_dict
from occfuse.core.fusion.combine import fuse_grids
from occfuse.core.fusion.methods import (
    ACCURACY_ORDER,
    FusionMethod,
    FusionSection,
    get_method,
    parse_sensors,
    rule_params,
    sources_for,
)
from occfuse.core.grid import Grid, GridSpec
from occfuse.errors import UsageError
from occfuse.io.grids import load_grid_input
from occfuse.io.hashing import file_sha256
from occfuse.io.stdio import check_stdin_once, is_stdio
from occfuse.stages.build_config import BuildConfig, with_poses
from occfuse.stages.build_grid import CameraInputs, SourceCache, build_sources
from occfuse.stages.outputs import GridOutputs, layer_arrays

log = logging.getLogger(__name__)

PathLike = str | os.PathLike[str]


@dataclass
class FuseResult:
    """The fused grid, its source grids by name (aligned to it) and the sources' health.

    The grid's ``meta`` is the provenance; :attr:`method` and :attr:`params` read it.
    """

    grid: Grid
    sources: dict[str, Grid]
    health: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def method(self) -> str:
        """The fusion method's name."""
        return str(self.grid.meta["method"])

    @property
    def params(self) -> dict[str, Any]:
        """The rule parameters the method used."""
        return dict(self.grid.meta.get("params") or {})

    def summary(self) -> dict[str, Any]:
        """What ``fuse --json`` prints: method, rule, parameters, inputs, sources, spec, health."""
        keys = ("method", "rule", "params", "inputs", "sources", "spec", "health")
        return {k: self.grid.meta[k] for k in keys if k in self.grid.meta}


@dataclass(frozen=True)
class FusionOptions:
    """The fusion options of the command line; ``None``: the config's value, else the default."""

    method: str | None = None
    threshold: float | None = None
    acc: int | None = None
    evidence_threshold: float | None = None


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


def _with_floor(
    method: FusionMethod, params: dict[str, Any], sensors: Sequence[Sequence[str]]
) -> dict[str, Any]:
    """``params`` and, for occfuse-evidence, which grids see the floor (a camera's alone).

    The camera observes the floor itself, so its free evidence says nothing stands there, a
    low box included; the laser's and the sonar's say so only in their own planes.
    """
    if method.rule != "occfuse-evidence":
        return params
    return {**params, "sees_floor": [list(s) == ["camera"] for s in sensors]}


def _latest_stamp(grids: Sequence[Grid]) -> dict[str, int]:
    """``{"stamp_ns": …}``, the latest of the grids' stamps (the last reading fused), or ``{}``
    when no grid has one (grid files from elsewhere)."""
    stamps = [
        s
        for s in (g.meta.get("stamp_ns") for g in grids)
        if isinstance(s, int) and not isinstance(s, bool)
    ]
    return {"stamp_ns": max(stamps)} if stamps else {}


def fuse_grid_files(
    paths: Sequence[PathLike], method_name: str | None, section: FusionSection | None = None
) -> FuseResult:
    """Fuse grid files (GRID1 the least accurate) by a method of :data:`METHODS`."""
    section = section or FusionSection()
    method = get_method(method_name or section.method)
    params = rule_params(method, section)
    names = _unique([str(p) for p in paths])
    check_stdin_once(paths)
    loaded = [load_grid_input(p) for p in paths]  # "-": a grid .npz from standard input
    grids = [g for g, _ in loaded]
    _check_grid_inputs(method, grids, names)
    assert method.rule is not None
    sensors = [g.meta.get("sensors") or [] for g in grids]
    grid, sources = fuse_grids(grids, names, method.rule, _with_floor(method, params, sensors))
    inputs = [
        {
            "path": str(p),
            "sha256": sha256,
            "sensors": g.meta.get("sensors"),
            "method": g.meta.get("method"),
        }
        for p, (g, sha256) in zip(paths, loaded, strict=True)
    ]
    meta = _provenance(method, params, grid.spec, inputs, _latest_stamp(grids))
    return FuseResult(Grid(grid.occupancy, grid.spec, grid.frame_id, meta), sources)


def fuse_log(
    log_path: PathLike,
    sensors: str | Sequence[str],
    method_name: str | None,
    config: BuildConfig | None = None,
    section: FusionSection | None = None,
    salvage: bool = False,
    progress: Callable[[float], None] | None = None,
    camera: CameraInputs | None = None,
    cache: SourceCache | None = None,
) -> FuseResult:
    """Build the source grids ``method`` needs from a log and fuse them (a Table I row).

    The grids are those of ``build-grid`` with the same models and config, built in one pass
    (:func:`~occfuse.stages.build_grid.build_sources`; from ``cache`` where it has them); the
    camera's with ``camera`` (its file and colour profile).
    """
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
    built = build_sources(
        log_path, sources, config, salvage, progress, camera if uses_camera else None, cache
    )
    health = {name: result.health_dicts() for name, result in built.items()}
    grids = [built[src.name].grid for src in sources]
    names = [src.name for src in sources]
    if method.rule is None:
        grid, by_name = grids[0], {names[0]: grids[0]}
    else:
        by_sensors = [src.sensors for src in sources]
        grid, by_name = fuse_grids(
            grids, names, method.rule, _with_floor(method, params, by_sensors)
        )
    inputs = [dict(grids[0].meta["inputs"][0])]  # the log, as hashed by the build
    if uses_camera:
        assert camera is not None
        inputs.append(
            {"path": str(camera.camera), "sha256": file_sha256(camera.camera), "role": "camera"}
        )
        if Path(camera.profile).is_file():
            inputs.append(
                {
                    "path": str(camera.profile),
                    "sha256": file_sha256(camera.profile),
                    "role": "profile",
                }
            )
    extra = {
        "sensors": list(parse_sensors(sensors)),
        "sources": [
            {"name": s.name, "sensors": list(s.sensors), "filter_sonar_with_laser": s.filter_sonar}
            for s in sources
        ],
        "config": {**to_dict(config), "fusion": to_dict(section)},
        "health": health,
        **_latest_stamp(grids),
    }
    meta = _provenance(method, params, grid.spec, inputs, extra)
    return FuseResult(Grid(grid.occupancy, grid.spec, grid.frame_id, meta), by_name, health)


_LOG_MAGIC = (b"\x89MCAP", b"#ROSBAG", b"SQLite format 3\x00")


def is_log(path: PathLike) -> bool:
    """Whether ``path`` names a log (a log file or a rosbag2 folder), not a grid.

    By suffix (``.mcap``, ``.bag``, ``.db3``), else by the file's first bytes, so a recorder's
    ``run.bag.active`` or a log without a suffix is a log too.
    """
    p = Path(path)
    if p.suffix.lower() in (".mcap", ".bag", ".db3"):
        return True
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    try:
        with p.open("rb") as f:
            head = f.read(16)
    except OSError:
        return False
    return head.startswith(_LOG_MAGIC)


def load_fuse_config(path: PathLike | None) -> tuple[BuildConfig, FusionSection]:
    """The build sections and the ``fusion`` section of a config file (defaults without one)."""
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
    outputs: GridOutputs,
    options: FusionOptions,
    sensors: str | Sequence[str] | None = None,
    config_path: PathLike | None = None,
    layers: bool = False,
    salvage: bool = False,
    progress: Callable[[float], None] | None = None,
    camera: PathLike | None = None,
    profile: PathLike | str | None = None,
    pose_options: dict[str, str | None] | None = None,
) -> FuseResult:
    """``occfuse fuse``: grid files or one log in, the fused grid (and viewing formats) out.

    ``options`` are the command line's fusion options (``None``: the config's, else the
    defaults). A single input that :func:`is_log` is a log, fused by :func:`fuse_log` with
    ``sensors``; otherwise the inputs are grid files fused by :func:`fuse_grid_files`. Outputs
    are checked before any work and written atomically; with ``layers`` the ``.npz`` also holds
    every source grid (keys ``layers``, ``layer_names``).
    """
    if layers and Path(outputs.output).suffix.lower() != ".npz" and not is_stdio(outputs.output):
        raise UsageError("--layers needs an .npz output", outputs.output, "write -o FUSED.npz")
    outputs.check([*inputs, config_path, *CameraInputs(camera, profile or "gaussian").files()])
    config, from_file = load_fuse_config(config_path)
    config = with_poses(config, **(pose_options or {}))
    section = _override(from_file, **dataclasses.asdict(options))
    if len(inputs) == 1 and is_log(inputs[0]):
        if sensors is None:
            raise UsageError(
                "fusing a log needs --sensors", inputs[0], "e.g. --sensors sonar,laser"
            )
        cam = None
        if camera is not None:
            cam = CameraInputs(camera, "gaussian" if profile is None else profile)
        result = fuse_log(inputs[0], sensors, None, config, section, salvage, progress, cam)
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
    write_fused(result, outputs, layers)
    return result


def write_fused(result: FuseResult, outputs: GridOutputs, layers: bool = False) -> None:
    """Write the fused grid, with its source grids as layers in the ``.npz`` if asked."""
    if not layers:
        outputs.write(result.grid)
        return
    outputs.write(result.grid, layer_arrays(result.sources), {"layers": list(result.sources)})
