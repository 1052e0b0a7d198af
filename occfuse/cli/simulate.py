"""``occfuse simulate``: a world file to a log a robot would write, with its ground truth."""

from __future__ import annotations

import click

from occfuse.cli.options import overwrite_opt
from occfuse.cli.progress import progress
from occfuse.errors import UsageError


@click.command(
    epilog="""\b
Examples:
  occfuse simulate configs/worlds/normal.yaml -o normal.mcap --seed 1
  occfuse simulate configs/worlds/doorway.yaml -o doorway.mcap --preview doorway.png
  occfuse simulate --calibration-pattern camera.yaml -o pattern.png

\b
Writes LOG.mcap and beside it LOG.pattern.yaml + .pgm (ROS map_server) and LOG.pattern.npz
(the ground-truth pattern grid) and LOG.truth.yaml (the true sensor and camera parameters).
World files are documented in configs/worlds/README.md.
"""
)
@click.argument("world", required=False, type=click.Path(dir_okay=False), metavar="WORLD.yaml")
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="The .mcap log to write (or the .png with --calibration-pattern).",
)
@click.option(
    "--seed",
    default=0,
    show_default=True,
    type=int,
    help="Seed of every random stream; the same world and seed give identical logs.",
)
@click.option(
    "--preview",
    type=click.Path(dir_okay=False),
    help="Also write a contact sheet PNG of eight camera frames.",
)
@click.option(
    "--calibration-pattern",
    "pattern_camera",
    type=click.Path(dir_okay=False),
    metavar="CAMERA.yaml",
    help="Instead of a log, write the straight-line calibration pattern (the paper's "
    "Fig. 2) as seen through this camera's distortion, and its .truth.yaml.",
)
@overwrite_opt
def simulate(
    world: str | None,
    output: str,
    seed: int,
    preview: str | None,
    pattern_camera: str | None,
    overwrite: bool,
) -> None:
    """Simulate WORLD.yaml: write a ROS 2 MCAP log and its pattern grid."""
    from occfuse.stages import simulate as api

    if pattern_camera is not None:
        if world is not None:
            raise UsageError("give either WORLD.yaml or --calibration-pattern, not both")
        for path in api.calibration_pattern(pattern_camera, output, overwrite):
            click.echo(f"wrote {path}", err=True)
        return
    if world is None:
        raise UsageError("missing WORLD.yaml", hint="see occfuse simulate --help")
    with progress("simulating") as update:
        result = api.simulate_file(world, output, seed, overwrite, preview, update)
    counts = ", ".join(f"{n} {k}" for k, n in sorted(result.counts.items()))
    click.echo(f"wrote {result.log}: {result.duration_s:.1f} s, {counts}", err=True)
