"""The sensor-fault logs of ``configs/robustness.yaml``: which world makes which file.

``python -m occfuse.stages.fault_samples out/fault_logs`` writes every fault log with its pattern
grid and truth file into ``out/fault_logs`` (about 21 MB, 15 s). They are not committed
to ``sample_logs/``: they are the sample situations (``configs/worlds/{doorway,low_obstacles}``)
with the simulator's fault injection (``configs/worlds/faults/*.yaml``), and the same seed
remakes them exactly.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path

from occfuse.stages.simulate import simulate_file

ROOT = Path(__file__).resolve().parents[2]
SEED = 0
#: fault log name -> world file under configs/worlds/faults
FAULT_LOGS = {
    "doorway_laser_maxrange_once": "doorway_laser_maxrange_once.yaml",
    "doorway_laser_maxrange": "doorway_laser_maxrange.yaml",
    "doorway_laser_dropout": "doorway_laser_dropout.yaml",
    "low_obstacles_sonar_crosstalk": "low_obstacles_sonar_crosstalk.yaml",
    "low_obstacles_camera_exposure": "low_obstacles_camera_exposure.yaml",
}


def write_fault_logs(
    out_dir: str | Path, root: Path = ROOT, names: Iterable[str] | None = None
) -> list[Path]:
    """Write the fault logs (all, or ``names``) and their sidecars into ``out_dir``.

    Existing files are replaced. Returns every file written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name in names if names is not None else FAULT_LOGS:
        world = root / "configs" / "worlds" / "faults" / FAULT_LOGS[name]
        written += simulate_file(world, out / f"{name}.mcap", SEED, True).outputs
    return written


if __name__ == "__main__":  # pragma: no cover
    for path in write_fault_logs(sys.argv[1] if len(sys.argv) > 1 else "out/fault_logs"):
        print(path)
