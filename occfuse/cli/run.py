"""``occfuse run``: a YAML pipeline over a matrix of situations and methods."""

from __future__ import annotations

import os
from pathlib import Path

import click

from occfuse.errors import UsageError


@click.command(
    epilog="""\b
Examples:
  occfuse run configs/paper-table1.yaml
  occfuse run configs/paper-table1.yaml -j 2 -o out/table1
  occfuse run my_batch.yaml --scheduler tcp://scheduler:8786

\b
Each (situation, method) job writes its grid, path, metrics and manifest under OUT/jobs/; a job
whose inputs, parameters and occfuse code are unchanged is skipped, so an interrupted run
resumes where it stopped. The report (table.md, table.csv, montage_*.png, potential_*.png) is
written to OUT.
Exit code 0 when every job succeeded, 1 otherwise.
"""
)
@click.argument("pipeline_file", type=click.Path(dir_okay=False), metavar="PIPELINE.yaml")
@click.option(
    "-j",
    "--jobs",
    "workers",
    default=1,
    show_default=True,
    type=click.IntRange(min=1, max=1024),
    help="Jobs run in parallel processes (at most one per job to run).",
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="Send the jobs to this Dask distributed scheduler (tcp://HOST:PORT).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(file_okay=False),
    help="Output folder (default: the pipeline's output key, else out/NAME).",
)
@click.option(
    "--overwrite",
    is_flag=True,
    help="Re-run every job, even those whose inputs and parameters are unchanged.",
)
def run(
    pipeline_file: str, workers: int, scheduler: str | None, output: str | None, overwrite: bool
) -> None:
    """Run every job of PIPELINE.yaml and write the report."""
    from occfuse.pipeline.run import run_pipeline

    if not Path(pipeline_file).is_file():
        raise UsageError("no such file", pipeline_file, "check the path")
    from occfuse.cli.progress import progress

    with progress("jobs") as update:
        summary = run_pipeline(
            pipeline_file, output, workers, scheduler, overwrite, lambda done, total: update(done)
        )
    for failure in summary.failures:
        click.echo(f"error: job {failure.name} failed: {failure.error}", err=True)
    click.echo(
        f"{summary.ran} ran, {summary.skipped} skipped, {len(summary.failures)} failed; "
        f"report in {summary.out}{os.sep}table.md",
        err=True,
    )
    if summary.table:
        click.echo(summary.table)
    if summary.failures:
        raise SystemExit(1)
