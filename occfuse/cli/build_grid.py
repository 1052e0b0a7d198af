"""``occfuse build-grid``: a log's sensor readings into an occupancy grid."""

from __future__ import annotations

import click

from occfuse.cli.options import (
    FiniteFloatRange,
    grid_output_opts,
    json_and_stdout,
    log_arg,
    overwrite_opt,
    pose_opts,
    salvage_opt,
    shown,
)
from occfuse.cli.progress import progress


@click.command(
    "build-grid",
    epilog="""\b
Examples:
  occfuse build-grid normal.mcap --sensor laser -o laser.npz --png laser.png
  occfuse build-grid doorway.mcap --sensor sonar --sensor laser --filter-sonar-with-laser \\
      -o one_grid_filtered.npz --map-yaml one_grid_filtered.yaml
  occfuse build-grid my_bag/ --sensor laser -c build.yaml -o map.npz --mcap-out map.mcap
  occfuse build-grid normal.mcap --sensor laser -o - | occfuse plan - --start 1,1 \\
      --goal 3,7 -o path.json
  occfuse build-grid low_obstacles.mcap --sensor camera --camera camera.yaml \\
      --profile profile.npz -o camera.npz --debug-dir debug/

\b
Several --sensor flags put all those sensors' readings into one grid (the paper's "one grid").
Poses come from the TF chain map -> base_link, else a pose topic (not a command such as
/goal_pose), else odom -> base_link, else an odometry topic (--pose-source); sensor mounts
from the TF tree or the config.
The config file (YAML) may set: grid (resolution, origin, size, extent_range), poses
(source, topic, fixed_frame, base_frame, static, max_gap), mapping (clamp_min, clamp_max),
laser (topic, mount, model), sonar (topic, mounts, model), filter (tau_abs, tau_rel,
occupied, min_seen) and camera (topic, max_range, every, visibility, model); see README.md.
""",
)
@log_arg
@click.option(
    "--sensor",
    "sensors",
    multiple=True,
    required=True,
    type=click.Choice(["laser", "sonar", "camera"]),
    help="A sensor to integrate (repeatable).",
)
@click.option(
    "--camera",
    "camera",
    type=click.Path(dir_okay=False),
    help="With --sensor camera: camera.yaml (from occfuse calibrate, a ROS "
    "camera_calibration YAML with a mount, or a simulator *.truth.yaml).",
)
@click.option(
    "--profile",
    default="gaussian",
    show_default=True,
    help="With --sensor camera: the colour profile, profile.npz or gaussian.",
)
@click.option(
    "--debug-dir",
    type=click.Path(file_okay=False),
    help="With --sensor camera: write the paper's Figs. 3-7 for one frame here.",
)
@click.option(
    "--debug-frame",
    default=0,
    show_default=True,
    type=click.IntRange(min=0),
    help="Which camera frame --debug-dir shows.",
)
@click.option(
    "-c",
    "--config",
    "config_path",
    type=click.Path(dir_okay=False),
    help="YAML file with models, topics and grid extent.",
)
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="The grid to write (.npz; .png or .yaml also accepted; - writes the .npz to "
    "standard output, for a pipe into plan - or fuse).",
)
@grid_output_opts
@click.option(
    "--filter-sonar-with-laser",
    "filter_sonar",
    is_flag=True,
    help="Drop sonar readings the laser contradicts, keep those it cannot see.",
)
@click.option(
    "--resolution",
    type=FiniteFloatRange(min=0, min_open=True),
    help="Cell size in metres (overrides the config).",
)
@pose_opts
@click.option("--json", "as_json", is_flag=True, help="Print the per-sensor health as JSON.")
@salvage_opt
@overwrite_opt
def build_grid(
    log: str,
    sensors: tuple[str, ...],
    camera: str | None,
    profile: str,
    debug_dir: str | None,
    debug_frame: int,
    config_path: str | None,
    output: str,
    png: str | None,
    map_yaml: str | None,
    mcap_out: str | None,
    filter_sonar: bool,
    resolution: float | None,
    pose_source: str | None,
    fixed_frame: str | None,
    base_frame: str | None,
    as_json: bool,
    salvage: bool,
    overwrite: bool,
) -> None:
    """Build an occupancy grid from the laser, sonar and/or camera of LOG."""
    json_and_stdout(as_json, output)
    if log == "-":
        from occfuse.errors import UsageError

        raise UsageError(
            "a log cannot be read from standard input", "-", "give the .mcap file or bag folder"
        )
    from occfuse.io import jsonout
    from occfuse.stages.build_grid import CameraInputs, build_grid_to_files
    from occfuse.stages.outputs import GridOutputs

    outputs = GridOutputs(output, png, map_yaml, mcap_out, overwrite)
    cam = None
    if camera is not None:
        cam = CameraInputs(camera, profile, debug_frame if debug_dir is not None else None)
    with progress("building grid", total=1.0) as update:
        result = build_grid_to_files(
            log,
            sensors,
            outputs,
            config_path=config_path,
            filter_sonar=filter_sonar,
            resolution=resolution,
            salvage=salvage,
            progress=update,
            camera=cam,
            debug_dir=debug_dir,
            pose_options={
                "source": pose_source,
                "fixed_frame": fixed_frame,
                "base_frame": base_frame,
            },
        )
    health = {k: v.as_dict() for k, v in result.health.items()}
    if as_json:
        doc = {"output": output, "poses": result.poses, "health": health}
        click.echo(jsonout.dumps(doc, indent=2))
        return
    click.echo(f"poses: {_describe(result.poses)}", err=True)
    for name, h in health.items():
        if name == "camera":
            click.echo(f"camera: {jsonout.dumps(h)}", err=True)
            continue
        extra = f", {h['blind_scans']} blind scans" if h.get("blind_scans") else ""
        if h.get("outside"):
            extra += f", {h['outside']} hits beyond the grid"
        if "filter" in h:
            extra += ", filter: " + ", ".join(f"{k} {v}" for k, v in sorted(h["filter"].items()))
        click.echo(
            f"{name}: {h['messages']} messages, {h['used']} readings used, "
            f"{h['max_range']} max range, {h['invalid']} invalid, "
            f"{h['pose_gap']} without pose{extra}",
            err=True,
        )
    if result.grid.meta.get("salvage"):
        click.echo(f"salvage: {result.grid.meta['salvage']}", err=True)
    click.echo(f"wrote {shown(output)}", err=True)


def _describe(poses: dict[str, object]) -> str:
    """The pose source in a few words (its warning is logged when the build starts)."""
    kind = poses.get("source")
    if kind == "tf":
        return f"TF {poses.get('fixed_frame')} -> {poses.get('base_frame')}"
    if kind in ("topic", "odom"):
        what = "odometry topic" if kind == "odom" else "pose topic"
        return f"{what} {poses.get('topic')}"
    return "static (a stationary sensor)" if kind == "static" else "-"
