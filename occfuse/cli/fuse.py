"""``occfuse fuse``: fuse grids, or a log's per-sensor grids, by a method of Table I."""

from __future__ import annotations

from typing import Any

import click

from occfuse.cli.options import (
    FiniteFloatRange,
    grid_output_opts,
    json_and_stdout,
    overwrite_opt,
    pose_opts,
    salvage_opt,
    shown,
)
from occfuse.cli.progress import progress
from occfuse.core.fusion.methods import METHODS
from occfuse.core.fusion.params import DEFAULT_ACC, DEFAULT_EVIDENCE_THRESHOLD, DEFAULT_THRESHOLD

_METHODS_HELP = "\n".join(f"  {name:22s} {m.summary}" for name, m in METHODS.items())


@click.command(
    "fuse",
    epilog=f"""\b
Examples:
  occfuse fuse sonar.npz laser.npz --method two-grid -o fused.npz --png fused.png
  occfuse fuse sonar_f.npz laser.npz --method two-grid-filtered-acc --acc 2 -o fused.npz
  occfuse build-grid doorway.mcap --sensor laser -o - | occfuse fuse sonar.npz - \\
      --method two-grid -o fused.npz
  occfuse fuse doorway.mcap --sensors sonar,laser --method two-grid-filtered -o fused.npz
  occfuse fuse low_obstacles.mcap --sensors sonar,laser --method occfuse-evidence \\
      -o fused.npz --layers --map-yaml fused.yaml
  occfuse fuse low_obstacles.mcap --sensors camera,sonar --method one-grid \\
      --camera camera.yaml --profile profile.npz -o camera_sonar.npz

\b
Methods:
{_METHODS_HELP}

\b
Order: GRID1 is the LEAST accurate sensor (the sonar), the last grid the most
accurate (camera, then laser). two-grid does not depend on the order; two-grid-acc
folds eq. 21 left to right (each grid more accurate than all before it);
occfuse-evidence takes GRID1 as the wide-beam sensor and the rest as precise ones.
From a LOG the grids are built and ordered sonar, camera, laser automatically.

\b
Grids must share the resolution and have origins a whole number of cells apart;
they are padded with unknown to the union of their extents. One GRID may be -, an
.npz read from standard input. The config (YAML) may
hold a fusion section (method, threshold, acc, evidence_threshold) besides the
build-grid sections; options given here override it.
""",
)
@click.argument(
    "inputs",
    nargs=-1,
    required=True,
    metavar="GRID1 GRID2 [GRID...] | LOG",
    type=click.Path(dir_okay=True, file_okay=True),
)
@click.option(
    "--method",
    type=click.Choice(list(METHODS)),
    metavar="METHOD",
    help="The fusion method (see below); or fusion.method in the config.",
)
@click.option(
    "--sensors",
    metavar="LIST",
    help="With a LOG: the sensors to fuse, comma-separated (e.g. sonar,laser).",
)
@click.option(
    "--camera",
    type=click.Path(dir_okay=False),
    help="With a LOG and the camera: camera.yaml (occfuse calibrate) or *.truth.yaml.",
)
@click.option("--profile", help="With a LOG and the camera: gaussian (default) or profile.npz.")
@click.option(
    "--threshold",
    type=FiniteFloatRange(0.5, 1.0, min_open=True),
    help=f"T_Occ of eq. 18-21 [default: {DEFAULT_THRESHOLD}].",
)
@click.option(
    "--acc",
    type=click.IntRange(min=0),
    help=f"Extra inaccuracy of the less accurate sensor, in cells (eq. 20; also the "
    f"neighbourhood of occfuse-evidence) [default: {DEFAULT_ACC}].",
)
@click.option(
    "--evidence-threshold",
    type=FiniteFloatRange(0.5, 1.0, min_open=True),
    help="occfuse-evidence: how sure the sonar must be of an obstacle no precise "
    f"sensor sees [default: {DEFAULT_EVIDENCE_THRESHOLD}].",
)
@click.option(
    "-c",
    "--config",
    "config_path",
    type=click.Path(dir_okay=False),
    help="YAML file: a fusion section and, for a LOG, the build-grid sections.",
)
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="The fused grid to write (.npz; .png or .yaml also accepted; - writes the .npz "
    "to standard output).",
)
@grid_output_opts
@click.option(
    "--layers", is_flag=True, help="Keep every source grid in the .npz (keys layers, layer_names)."
)
@pose_opts
@click.option("--json", "as_json", is_flag=True, help="Print the provenance as JSON.")
@salvage_opt
@overwrite_opt
def fuse(
    inputs: tuple[str, ...],
    method: str | None,
    sensors: str | None,
    camera: str | None,
    profile: str | None,
    threshold: float | None,
    acc: int | None,
    evidence_threshold: float | None,
    config_path: str | None,
    output: str,
    png: str | None,
    map_yaml: str | None,
    mcap_out: str | None,
    layers: bool,
    pose_source: str | None,
    fixed_frame: str | None,
    base_frame: str | None,
    as_json: bool,
    salvage: bool,
    overwrite: bool,
) -> None:
    """Fuse occupancy grids (GRID1 the least accurate), or build and fuse those of a LOG."""
    json_and_stdout(as_json, output)
    from occfuse.io import jsonout
    from occfuse.stages.fuse import FusionOptions, fuse_to_files
    from occfuse.stages.outputs import GridOutputs

    with progress("fusing", total=1.0) as update:
        result = fuse_to_files(
            inputs,
            GridOutputs(output, png, map_yaml, mcap_out, overwrite),
            FusionOptions(method, threshold, acc, evidence_threshold),
            sensors=sensors,
            config_path=config_path,
            layers=layers,
            salvage=salvage,
            progress=update,
            camera=camera,
            profile=profile,
            pose_options={
                "source": pose_source,
                "fixed_frame": fixed_frame,
                "base_frame": base_frame,
            },
        )
    if as_json:
        click.echo(jsonout.dumps({"output": output, **result.summary()}, indent=2))
        return
    params = ", ".join(f"{k} {v}" for k, v in result.params.items())
    click.echo(
        f"fused {' + '.join(result.sources)} by {result.method}"
        f"{' (' + params + ')' if params else ''}",
        err=True,
    )
    health: dict[str, dict[str, dict[str, Any]]] = result.grid.meta.get("health") or {}
    for source, by_sensor in health.items():
        for sensor, h in by_sensor.items():
            shares = ", ".join(
                f"{100 * v:.0f} % {k.replace('_', ' ')}"
                for k, v in (h.get("share") or {}).items()
                if v
            )
            click.echo(
                f"  {source}: {sensor}: {h.get('messages', 0)} messages"
                f"{', ' + shares if shares else ''}",
                err=True,
            )
    salvaged = {str(g.meta["salvage"]) for g in result.sources.values() if g.meta.get("salvage")}
    for line in sorted(salvaged):  # (the sources of one log share its salvage)
        click.echo(f"salvage: {line}", err=True)
    click.echo(f"wrote {shown(output)}", err=True)
