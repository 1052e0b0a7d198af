"""Option decorators shared by the commands."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import click

F = TypeVar("F", bound=Callable[..., Any])

overwrite_opt = click.option("--overwrite", is_flag=True, help="Replace output files that exist.")
json_opt = click.option(
    "--json", "as_json", is_flag=True, help="Print JSON to stdout instead of a table."
)
salvage_opt = click.option(
    "--salvage",
    is_flag=True,
    help="Read a damaged log as far as possible: skip bad chunks, stop at a truncation, and "
    "report how many messages were recovered and lost.",
)
log_arg = click.argument("log", type=click.Path(dir_okay=True, file_okay=True), metavar="LOG")


STDIO_HELP = "- for standard output"


def shown(path: str) -> str:
    """An output's name in a summary line (``-`` is standard output)."""
    return "standard output" if path == "-" else path


def json_and_stdout(as_json: bool, output: str | None) -> None:
    """Refuse ``--json`` with ``-o -``: both would go to standard output."""
    if as_json and output == "-":
        from occfuse.errors import UsageError

        raise UsageError(
            "--json and -o - both write to standard output",
            "-",
            "give -o a file name, or drop --json (the summary goes to stderr)",
        )


def grid_output_opts(f: F) -> F:
    """``--png``, ``--map-yaml`` and ``--mcap-out``: the viewing formats of a grid output."""
    for opt in reversed(
        [
            click.option(
                "--png",
                type=click.Path(dir_okay=False),
                help="Also write a PNG (+ .yaml sidecar; unknown cells transparent, so "
                "map_server loads them as -1). With --map-yaml of the same stem the PNG gets "
                "no sidecar of its own: that map.yaml (+ .pgm) is its YAML.",
            ),
            click.option(
                "--map-yaml",
                type=click.Path(dir_okay=False),
                help="Also write a ROS map_server map.yaml + .pgm (trinary).",
            ),
            click.option(
                "--mcap-out",
                type=click.Path(dir_okay=False),
                help="Also write the grid as nav_msgs/OccupancyGrid in an MCAP file (stamped "
                "at the last reading's time).",
            ),
        ]
    ):
        f = opt(f)
    return f


class FiniteFloatRange(click.FloatRange):
    """``click.FloatRange`` that also refuses NaN and infinities (which pass its comparisons)."""

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        number = super().convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return number


POSE_SOURCES = ("auto", "topic", "tf", "odom", "static")


def pose_opts(f: F) -> F:
    """``--pose-source``, ``--fixed-frame``, ``--base-frame``: where the robot's poses come from."""
    for opt in reversed(
        [
            click.option(
                "--pose-source",
                type=click.Choice(POSE_SOURCES),
                help="Poses from a pose topic, the TF tree (--fixed-frame -> --base-frame), an "
                "odometry topic, or static (a stationary sensor at poses.static in the config). "
                "Default auto: TF from map, else a pose topic (not a command such as "
                "/goal_pose), else TF from odom, else odometry.",
            ),
            click.option(
                "--fixed-frame",
                metavar="FRAME",
                help="With TF poses: the world frame (default map, else odom).",
            ),
            click.option(
                "--base-frame",
                metavar="FRAME",
                help="The robot frame poses are of and sensor mounts are looked up from "
                "(default base_link, or base_footprint when only it exists).",
            ),
        ]
    ):
        f = opt(f)
    return f
