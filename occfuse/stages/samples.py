"""The shipped sample logs: which world makes which file, and a function that remakes them all.

``python -m occfuse.stages.samples sample_logs`` rewrites every sample log, its pattern grid, truth
file and preview from ``configs/``; a test checks that the result equals the committed files.
"""

from __future__ import annotations

import sys
from pathlib import Path

from occfuse.stages.simulate import calibration_pattern, simulate_file

ROOT = Path(__file__).resolve().parents[2]
SEED = 0
#: sample log name -> world file under configs/worlds
LOGS = {
    "normal": "normal.yaml",
    "doorway": "doorway.yaml",
    "low_obstacles": "low_obstacles.yaml",
    "calib_ground": "calib_ground.yaml",
    "calib_profile": "calib_profile.yaml",
}
PATTERN_CAMERA = "configs/cameras/office.yaml"


def write_samples(out_dir: str | Path, root: Path = ROOT, previews: bool = True) -> list[Path]:
    """Write every sample log (and its sidecars) into ``out_dir``, replacing what is there."""
    out = Path(out_dir)
    written: list[Path] = []
    for name, world in LOGS.items():
        log = out / f"{name}.mcap"
        preview = out / "previews" / f"{name}.png" if previews else None
        if preview is not None:
            preview.parent.mkdir(parents=True, exist_ok=True)
        result = simulate_file(root / "configs" / "worlds" / world, log, SEED, True, preview)
        written += result.outputs
    written += calibration_pattern(root / PATTERN_CAMERA, out / "calib_pattern.png", True)
    return written


if __name__ == "__main__":  # pragma: no cover
    for path in write_samples(sys.argv[1] if len(sys.argv) > 1 else ROOT / "sample_logs"):
        print(path)
