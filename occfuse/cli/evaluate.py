"""``occfuse evaluate``: the safety of a planned path, and a grid's quality, against a pattern."""

from __future__ import annotations

import sys
from typing import Any

import click

from occfuse.cli.options import FiniteFloatRange, overwrite_opt


@click.command(
    epilog="""\b
Examples:
  occfuse evaluate path.json --pattern sample_logs/low_obstacles.pattern.yaml
  occfuse evaluate path.json --pattern low_obstacles.pattern.npz --grid fused.npz --json
  occfuse plan fused.npz --start 1,1 --goal 3,7 -o - | occfuse evaluate - --pattern P.npz

\b
Safety (eq. 28-29): the minimum and average distance from the path (sampled every half pattern
cell, each sample where it lies) to the nearest pattern obstacle cell's centre, in metres and in
cells of --cell-size (the paper's 10 cm); collision when the minimum
is below the robot radius, below_diameter the paper's criterion. With --grid: confusion counts,
F1 and IoU of occupied cells within --tolerance cells, Cohen's kappa, coverage, the share of
pattern obstacles the grid calls free, cross-entropy, all on the pattern's cells (the grid is
resampled onto them: counts and --tolerance are pattern cells). A path or grid in another
frame than the pattern, or wholly outside it, is an error; waypoints partly outside are scored
at clearance 0, with a warning. One input may be -, read from standard input (PATH.json from
occfuse plan ... -o -, or an .npz grid for --pattern or --grid).
"""
)
@click.argument("path_file", type=click.Path(dir_okay=False, allow_dash=True), metavar="PATH.json")
@click.option(
    "--pattern",
    required=True,
    type=click.Path(dir_okay=False),
    help="The ground-truth grid (.npz, or a map.yaml in trinary or scale mode).",
)
@click.option(
    "--grid",
    "grid_file",
    type=click.Path(dir_okay=False),
    help="Also score this grid against the pattern.",
)
@click.option(
    "--robot-radius",
    default=0.2,
    show_default=True,
    type=FiniteFloatRange(min=0),
    help="Metres; collision below it.",
)
@click.option(
    "--cell-size",
    default=0.1,
    show_default=True,
    type=FiniteFloatRange(min=0, min_open=True),
    help="Cells of the reported safety, m.",
)
@click.option(
    "--tolerance",
    default=1,
    show_default=True,
    type=click.IntRange(min=0),
    help="Pattern cells, for matching occupied cells of --grid (compared on the pattern's cells).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    help="Also write the JSON to this file (METRICS.json, as occfuse run's metrics.json).",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON to stdout.")
@overwrite_opt
def evaluate(
    path_file: str,
    pattern: str,
    grid_file: str | None,
    robot_radius: float,
    cell_size: float,
    tolerance: int,
    output: str | None,
    as_json: bool,
    overwrite: bool,
) -> None:
    """Score PATH.json (from occfuse plan) against a pattern grid."""
    from occfuse.io import jsonout
    from occfuse.stages.evaluate import EvaluateParams, evaluate_to_files

    params = EvaluateParams(robot_radius, cell_size, tolerance)
    result = evaluate_to_files(path_file, pattern, grid_file, params, output, overwrite)
    for warning in result.warnings:
        click.echo(f"warning: {path_file}: {warning}", err=True)
    if as_json:
        click.echo(jsonout.dumps(result.document(), indent=2))
        return
    _print(result.document())


def _print(result: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(width=None if sys.stdout.isatty() else 120)
    s = result["safety"]
    from pathlib import Path

    name = Path(str(result["path"])).name
    table = Table(title=f"{name} on {Path(str(result['pattern'])).name}")
    table.add_column("measure")
    table.add_column("value", justify="right")
    if not s["found"]:
        table.add_row("found", "no path")
    else:
        cells = s["cell_size"]
        table.add_row("min safety", f"{s['min_cells']:.2f} cells ({s['min_m']:.3f} m)")
        table.add_row("avg safety", f"{s['avg_cells']:.2f} cells ({s['avg_m']:.3f} m)")
        table.add_row("cell size", f"{cells:g} m")
        table.add_row("path length", f"{s['length_m']:.2f} m")
        table.add_row("collision (< radius)", str(s["collision"]))
        table.add_row("below the diameter", str(s["below_diameter"]))
    console.print(table)
    q = result.get("grid_quality")
    if q:
        gq = Table(
            title=f"{Path(str(result['grid'])).name}, tolerance {q['tolerance']} pattern cells"
        )
        gq.add_column("measure")
        gq.add_column("value", justify="right")
        for key in (
            "tp",
            "fp",
            "fn",
            "precision",
            "recall",
            "f1",
            "iou",
            "kappa",
            "coverage",
            "free_agreement",
            "obstacles_called_free",
            "cross_entropy",
        ):
            v = q[key]
            gq.add_row(key, f"{v:.4f}" if isinstance(v, float) else str(v))
        console.print(gq)
