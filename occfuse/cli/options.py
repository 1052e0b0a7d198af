"""Option decorators shared by the commands."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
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


class LazyChoice(click.Choice):
    """``click.Choice`` whose choices come from ``load()`` when first needed, not at import.

    For choices kept in a module too heavy to import while the commands are registered (the
    fusion methods' table loads numpy): ``load`` runs when an option value is checked or the
    choices are shown.
    """

    def __init__(self, load: Callable[[], Iterable[str]], case_sensitive: bool = True) -> None:
        self._load: Callable[[], Iterable[str]] | None = load
        self._choices: tuple[str, ...] = ()
        self.case_sensitive = case_sensitive

    @property
    def choices(self) -> tuple[str, ...]:
        if self._load is not None:
            self._choices, self._load = tuple(self._load()), None
        return self._choices

    @choices.setter
    def choices(self, value: Iterable[str]) -> None:
        self._choices, self._load = tuple(value), None


class LateHelpCommand(click.Command):
    """A command whose epilog and option help have ``{name}`` fields filled in when shown.

    ``help_fields()`` returns the values; it runs the first time the help is formatted, so that
    values living in heavy modules (defaults, the method table) are not imported at start-up.
    Literal braces in that help must be doubled, as for :meth:`str.format`.
    """

    def __init__(
        self, *args: Any, help_fields: Callable[[], dict[str, object]], **kwargs: Any
    ) -> None:
        super().__init__(*args, **kwargs)
        self._help_fields: Callable[[], dict[str, object]] | None = help_fields

    def format_help(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        if self._help_fields is not None:
            fields, self._help_fields = self._help_fields(), None
            if self.epilog:
                self.epilog = self.epilog.format_map(fields)
            for param in self.params:
                if isinstance(param, click.Option) and param.help:
                    param.help = param.help.format_map(fields)
        super().format_help(ctx, formatter)
