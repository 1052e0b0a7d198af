"""``occfuse build-grid``: a log's sensor readings into an occupancy grid."""

from __future__ import annotations

import json

import click

from occfuse.cli.options import log_arg, overwrite_opt, salvage_opt
from occfuse.cli.progress import progress


@click.command(
    "build-grid",
    epilog="""\b
Examples:
  occfuse build-grid normal.mcap --sensor laser -o laser.npz --png laser.png
  occfuse build-grid doorway.mcap --sensor sonar --sensor laser --filter-sonar-with-laser \\
      -o one_grid_filtered.npz --map-yaml one_grid_filtered.yaml
  occfuse build-grid my_bag/ --sensor laser -c build.yaml -o map.npz --mcap-out map.mcap

\b
Several --sensor flags put all those sensors' readings into one grid (the paper's "one grid").
The config file (YAML) may set: grid (resolution, origin, size, extent_range), poses (topic,
max_gap), mapping (clamp_min, clamp_max), laser (topic, mount, model), sonar (topic, mounts,
model) and filter (tau_abs, tau_rel, occupied, min_seen); see README.md.
""",
)
@log_arg
@click.option("--sensor", "sensors", multiple=True, required=True,
              type=click.Choice(["laser", "sonar"]), help="A sensor to integrate (repeatable).")
@click.option("-c", "--config", "config_path", type=click.Path(dir_okay=False),
              help="YAML file with models, topics and grid extent.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="The grid to write (.npz; .png or .yaml also accepted).")
@click.option("--png", type=click.Path(dir_okay=False), help="Also write a PNG (+ .yaml sidecar).")
@click.option("--map-yaml", type=click.Path(dir_okay=False),
              help="Also write a ROS map_server map.yaml + .pgm.")
@click.option("--mcap-out", type=click.Path(dir_okay=False),
              help="Also write the grid as nav_msgs/OccupancyGrid in an MCAP file.")
@click.option("--filter-sonar-with-laser", "filter_sonar", is_flag=True,
              help="Drop sonar readings the laser contradicts, keep those it cannot see.")
@click.option("--resolution", type=click.FloatRange(min=0, min_open=True),
              help="Cell size in metres (overrides the config).")
@click.option("--json", "as_json", is_flag=True, help="Print the per-sensor health as JSON.")
@salvage_opt
@overwrite_opt
def build_grid(log: str, sensors: tuple[str, ...], config_path: str | None, output: str,
               png: str | None, map_yaml: str | None, mcap_out: str | None, filter_sonar: bool,
               resolution: float | None, as_json: bool, salvage: bool, overwrite: bool) -> None:
    """Build an occupancy grid from the laser and/or sonar of LOG."""
    from occfuse.stages import build_grid_to_files

    with progress("building grid", total=1.0) as update:
        result = build_grid_to_files(
            log, sensors, output, config_path=config_path, png=png, map_yaml=map_yaml,
            mcap_out=mcap_out, filter_sonar=filter_sonar, resolution=resolution,
            salvage=salvage, overwrite=overwrite, progress=update,
        )
    health = {k: v.as_dict() for k, v in result.health.items()}
    if as_json:
        click.echo(json.dumps({"output": output, "health": health}, indent=2))
        return
    for name, h in health.items():
        extra = ""
        if "filter" in h:
            extra = ", filter: " + ", ".join(f"{k} {v}" for k, v in sorted(h["filter"].items()))
        click.echo(f"{name}: {h['messages']} messages, {h['used']} readings used, "
                   f"{h['max_range']} max range, {h['invalid']} invalid, "
                   f"{h['pose_gap']} without pose{extra}", err=True)
    click.echo(f"wrote {output}", err=True)
