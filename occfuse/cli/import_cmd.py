"""``occfuse import``: other log formats to ROS 2 MCAP."""

from __future__ import annotations

import click

from occfuse.cli.options import FiniteFloatRange, overwrite_opt
from occfuse.cli.progress import progress


@click.group("import")
def import_group() -> None:
    """Convert logs of other formats to ROS 2 MCAP (the topics of docs/ARCHITECTURE.md)."""


@import_group.command(
    "carmen",
    epilog="""\b
Examples:
  occfuse import carmen intel.clf.bz2 -o intel.mcap
  occfuse import carmen intel-corrected.log.gz -o intel.mcap --max-range 50

\b
Reads FLASER, RLASER, ROBOTLASER1, ODOM, TRUEPOS and PARAM lines (plain, .gz or .bz2) and
writes /scan (/scan_rear), /pose (the robot pose from the laser pose), /odom, /truepos and
/tf_static. Malformed lines are skipped and reported with their line numbers. The log is
read twice: first for each laser's no-return range (reported in the summary; those readings
are written as inf, REP 117, so build-grid counts them as max range) and for whether the poses
are plain odometry (a raw .clf without corrected poses: warned, since the map will drift).
""",
)
@click.argument("log", type=click.Path(dir_okay=False), metavar="LOG")
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="The .mcap file to write.",
)
@click.option(
    "--max-range",
    type=FiniteFloatRange(min=0, min_open=True),
    help="Readings at or beyond this (m) become inf (no return). Default: the log's "
    "PARAM, else the laser's no-return value found in the readings (its largest reading, "
    "when a sizeable share sits exactly there: 81.83 m on a SICK LMS), else 80 m.",
)
@overwrite_opt
def carmen(log: str, output: str, max_range: float | None, overwrite: bool) -> None:
    """Convert the CARMEN text log LOG to a ROS 2 MCAP log."""
    from occfuse.stages.import_carmen import import_carmen_to_files

    with progress("importing") as update:
        report = import_carmen_to_files(log, output, overwrite, max_range, update)
    if report.malformed:
        click.echo(f"warning: {log}: {report.malformed} malformed line(s) skipped", err=True)
    odometry = report.odometry_warning()
    if odometry is not None:
        click.echo(f"warning: {log}: {odometry}", err=True)
    click.echo(f"wrote {output}: {report.summary()}", err=True)
