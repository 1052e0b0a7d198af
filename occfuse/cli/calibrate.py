"""``occfuse calibrate``: the camera's distortion, ground plane and colour profiles."""

from __future__ import annotations

from typing import Any

import click

from occfuse.cli.options import log_arg, overwrite_opt

_camera_opt = click.option(
    "--camera",
    required=True,
    type=click.Path(dir_okay=False),
    help="camera.yaml (from 'calibrate distortion', or K/D + mount).",
)
_out_opt = click.option(
    "-o", "--output", required=True, type=click.Path(dir_okay=False), help="The file to write."
)
_json_opt = click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")


def _report(name: str, data: dict[str, Any], output: str, as_json: bool) -> None:
    from occfuse.io import jsonout

    if as_json:
        click.echo(jsonout.dumps({"output": output, name: data}, indent=2))
        return
    for key, value in data.items():
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        click.echo(f"{name} {key}: {text}", err=True)
    click.echo(f"wrote {output}", err=True)


@click.group("calibrate", short_help="Calibrate the camera: distortion, ground plane, colours.")
def calibrate() -> None:
    """Calibrate the camera: distortion (eq. 1-3), ground plane (eq. 4-7), profiles (eq. 11-13).

    \b
    Examples:
      occfuse calibrate distortion calib_pattern.png -o camera.yaml
      occfuse calibrate ground calib_ground.mcap --camera camera.yaml -o camera.yaml --overwrite
      occfuse calibrate profile calib_profile.mcap --camera camera.yaml -o profile.npz
    """


@calibrate.command("distortion")
@click.argument("pattern", type=click.Path(exists=True, dir_okay=False))
@_out_opt
@click.option(
    "--camera",
    type=click.Path(exists=True, dir_okay=False),
    help="An existing camera.yaml whose floor/mount parts are kept.",
)
@_json_opt
@overwrite_opt
def distortion(
    pattern: str, output: str, camera: str | None, as_json: bool, overwrite: bool
) -> None:
    """Fit uc, vc, p1, p2, p3 to the straight lines of PATTERN (the paper's Fig. 2)."""
    from occfuse.stages.calibrate import calibrate_distortion

    fit = calibrate_distortion(pattern, output, overwrite, camera)
    _report("distortion", fit.report(), output, as_json)


@calibrate.command("ground")
@log_arg
@_camera_opt
@_out_opt
@_json_opt
@overwrite_opt
def ground(log: str, camera: str, output: str, as_json: bool, overwrite: bool) -> None:
    """Fit Δu, Δv, X, Y, xcam, ycam, α to the reference-box passes of LOG (robot still)."""
    from occfuse.stages.calibrate import calibrate_ground

    fit = calibrate_ground(log, camera, output, overwrite)
    _report("ground", fit.report(), output, as_json)


@calibrate.command("profile")
@log_arg
@_camera_opt
@click.option(
    "--labels",
    default="laser",
    show_default=True,
    help="'laser', or a pattern grid (map.yaml or .npz) to label pixels with.",
)
@click.option(
    "--images",
    default=30,
    show_default=True,
    type=click.IntRange(min=1),
    help="How many evenly spaced images to train on.",
)
@_out_opt
@_json_opt
@overwrite_opt
def profile(
    log: str, camera: str, labels: str, images: int, output: str, as_json: bool, overwrite: bool
) -> None:
    """Learn the 20x20x20 HSV histograms (eq. 13) and the floor colour (eq. 11-12) from LOG."""
    from occfuse.stages.calibrate import calibrate_profile

    report = calibrate_profile(log, camera, labels, output, overwrite, images)
    _report("profile", report.as_dict(), output, as_json)
