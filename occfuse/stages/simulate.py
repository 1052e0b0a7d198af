"""Entry points of the simulator for the CLI and for Python users."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from occfuse.config import load_yaml, parse_section, yaml_dump
from occfuse.io.atomic import atomic_paths, check_outputs
from occfuse.sim.simulate import SimResult, simulate
from occfuse.sim.world import CameraSpec, load_world


def simulate_file(
    world_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    seed: int = 0,
    overwrite: bool = False,
    preview: str | os.PathLike[str] | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Load a world file and simulate it (see :func:`occfuse.sim.simulate.simulate`)."""
    world = load_world(world_path)
    return simulate(world, out, seed, overwrite, preview, progress)


def calibration_pattern(
    camera_path: str | os.PathLike[str], out: str | os.PathLike[str], overwrite: bool = False
) -> list[Path]:
    """Write the distortion calibration pattern for a camera file and its ``.truth.yaml``.

    The camera file holds the keys of a world's ``sensors.camera`` section.
    """
    import cv2

    from occfuse.sim.camera.pattern import calibration_truth, render_calibration_pattern

    spec = parse_section(CameraSpec, load_yaml(camera_path), "camera", camera_path)
    png = Path(out)
    truth = png.with_suffix(".truth.yaml")
    check_outputs([png, truth], overwrite)
    image = render_calibration_pattern(spec)
    with atomic_paths([png, truth], overwrite) as (tmp_png, tmp_truth):
        ok, encoded = cv2.imencode(".png", image)  # in memory: write errors are Python's own
        if not ok:  # pragma: no cover - OpenCV does not fail on a valid uint8 image
            raise OSError(f"cannot encode {png}")
        tmp_png.write_bytes(encoded.tobytes())
        tmp_truth.write_text(yaml_dump({"camera": calibration_truth(spec)}))
    return [png, truth]
