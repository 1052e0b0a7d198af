"""``occfuse plan``: a path on a grid by the harmonic potential field of the paper's Section IV."""

from __future__ import annotations

import logging
import math

import click

from occfuse.cli.options import FiniteFloatRange, overwrite_opt, shown
from occfuse.cli.progress import progress
from occfuse.core.planning import FREE, OCCUPIED, PATHS, SOLVERS

log = logging.getLogger(__name__)


def _pair(ctx: click.Context, param: click.Parameter, value: str) -> tuple[float, float]:
    """``"A,B"`` as two numbers."""
    try:
        a, b = (float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected two numbers A,B, got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise click.BadParameter(f"expected two finite numbers A,B, got {value!r}")
    return a, b


@click.command(
    "plan",
    epilog="""\b
Examples:
  occfuse plan fused.npz --start 1.0,1.0 --goal 3.0,7.0 -o path.json --png path.png
  occfuse plan map.yaml --start 30,30 --goal 150,70 --cells -o path.json --csv path.csv
  occfuse plan big.npz --start=-12.5,3 --goal 40,18 --solver fast -o path.json \\
      --potential u.png --safe-distance 0
  occfuse plan fused.npz --start 1,1 --goal 3,7 -o path.json --mcap-out plan.mcap
      (/map and /plan, to open in Foxglove or RViz)

\b
Obstacles are cells with P > --occupied; unknown cells (between the thresholds) count as
obstacles unless --unknown free. They are grown by --robot-radius (the configuration
space of a disc robot; give the diameter to follow the paper's wording literally), then
softened over --safe-distance (eq. 26; 0 gives the plain harmonic field of eq. 25).
Solvers: exact (the true field, unlimited range; default), fast (exact on a tube around a
coarse plan, for large maps), paper-gs (the paper's Gauss-Seidel, iterations = grid size).
Without --potential, exact and fast solve only as far as the path needs (the same path).
The path follows the field's gradient (waypoints half a cell apart); --path cells steps to
the 8-neighbour of largest U as the paper does (cell centres; it cuts no corner).
Exit code 3 when start and goal are not connected (PATH.json then says found: false).
On a terminal a progress bar shows the solve.
GRID - reads a grid .npz from standard input; -o - writes the path JSON to standard
output (the summary line goes to stderr), e.g.
  occfuse build-grid LOG --sensor laser -o - | occfuse plan - --start 1,1 --goal 3,7 -o - \\
      | occfuse evaluate - --pattern LOG.pattern.npz
""",
)
@click.argument("grid", type=click.Path(dir_okay=False, allow_dash=True), metavar="GRID")
@click.option(
    "--start",
    required=True,
    callback=_pair,
    metavar="X,Y",
    help="Start in world coordinates (m), or ROW,COL with --cells.",
)
@click.option(
    "--goal",
    required=True,
    callback=_pair,
    metavar="X,Y",
    help="Goal in world coordinates (m), or ROW,COL with --cells.",
)
@click.option(
    "--cells", is_flag=True, help="--start and --goal are cells ROW,COL (row 0 at the lowest y)."
)
@click.option(
    "--robot-radius",
    type=FiniteFloatRange(min=0),
    default=0.2,
    show_default=True,
    help="Grow obstacles by this radius (m).",
)
@click.option(
    "--safe-distance",
    type=FiniteFloatRange(min=0),
    default=0.5,
    show_default=True,
    help="Soften obstacles over this distance (m), eq. 26-27; 0 for eq. 25.",
)
@click.option(
    "--solver",
    type=click.Choice(list(SOLVERS)),
    default="exact",
    show_default=True,
    help="How the potential is computed.",
)
@click.option(
    "--path",
    "path_kind",
    type=click.Choice(list(PATHS)),
    default="gradient",
    show_default=True,
    help="Follow the potential's gradient (waypoints half a cell apart), or step to the "
    "8-neighbour of largest U (cell centres).",
)
@click.option(
    "--unknown",
    type=click.Choice(["obstacle", "free"]),
    default="obstacle",
    show_default=True,
    help="How unknown cells are planned.",
)
@click.option(
    "--occupied",
    type=FiniteFloatRange(0, 1),
    default=OCCUPIED,
    show_default=True,
    help="Obstacle where P is above this.",
)
@click.option(
    "--free",
    "free_",
    type=FiniteFloatRange(0, 1),
    default=FREE,
    show_default=True,
    help="Free where P is below this (unknown in between).",
)
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="The path to write (PATH.json; - for standard output).",
)
@click.option("--csv", type=click.Path(dir_okay=False), help="Also write x,y waypoints (m).")
@click.option(
    "--png",
    type=click.Path(dir_okay=False),
    help="Also write the grid with grown obstacles and the path.",
)
@click.option(
    "--potential",
    type=click.Path(dir_okay=False),
    help="Also write ln U as an 8-bit image (U = 0 black); the field is then solved everywhere.",
)
@click.option(
    "--mcap-out",
    type=click.Path(dir_okay=False),
    help="Also write the grid (/map, nav_msgs/OccupancyGrid) and the path (/plan, "
    "nav_msgs/Path) to an MCAP file, for Foxglove or RViz.",
)
@overwrite_opt
def plan(
    grid: str,
    start: tuple[float, float],
    goal: tuple[float, float],
    cells: bool,
    robot_radius: float,
    safe_distance: float,
    solver: str,
    path_kind: str,
    unknown: str,
    occupied: float,
    free_: float,
    output: str,
    csv: str | None,
    png: str | None,
    potential: str | None,
    mcap_out: str | None,
    overwrite: bool,
) -> None:
    """Plan a path on GRID from --start to --goal and write it to PATH.json."""
    from occfuse.core.planning.planner import PlanParams
    from occfuse.stages.plan import PlanOutputs, plan_to_files

    params = PlanParams(
        robot_radius_m=robot_radius,
        safe_distance_m=safe_distance,
        occupied=occupied,
        free=free_,
        unknown=unknown,  # type: ignore[arg-type]
        solver=solver,
        path=path_kind,
    )
    outputs = PlanOutputs(output, csv, png, potential, overwrite, mcap_out)
    with progress("planning", total=1.0) as update:
        planned = plan_to_files(grid, start, goal, outputs, params, cells=cells, progress=update)
    result, doc = planned.plan, planned.document
    for warning in result.warnings:
        log.warning(warning)
    clear = doc["min_clearance_m"]  # None on a grid without obstacles
    clearance = f"{clear:.3f} m" if clear is not None else "unbounded (no obstacle in the grid)"
    click.echo(
        f"path: {len(result.points)} {'waypoints' if path_kind == 'gradient' else 'cells'}, "
        f"{doc['length_m']:.2f} m, min clearance "
        f"{clearance} ({solver}, {result.iterations} iterations); wrote {shown(output)}",
        err=True,
    )


plan_command = plan
