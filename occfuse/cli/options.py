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


def grid_output_opts(f: F) -> F:
    """``--png``, ``--map-yaml`` and ``--mcap-out``: the viewing formats of a grid output."""
    for opt in reversed(
        [
            click.option(
                "--png", type=click.Path(dir_okay=False), help="Also write a PNG (+ .yaml sidecar)."
            ),
            click.option(
                "--map-yaml",
                type=click.Path(dir_okay=False),
                help="Also write a ROS map_server map.yaml + .pgm.",
            ),
            click.option(
                "--mcap-out",
                type=click.Path(dir_okay=False),
                help="Also write the grid as nav_msgs/OccupancyGrid in an MCAP file.",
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
                "Default auto: a pose topic, else TF from map, else TF from odom, else odometry.",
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
