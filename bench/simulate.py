"""Simulation speed on the sample worlds: simulated seconds per wall-clock second.

Target (issue: Simulator): at least 20x faster than real time for each sample log.
Prints figures; never fails on time.

    python bench/simulate.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from occfuse.sim.simulate import simulate
from occfuse.sim.world import load_world

WORLDS = Path(__file__).resolve().parents[1] / "configs" / "worlds"


def main() -> None:
    print(f"{'world':<16}{'log s':>8}{'wall s':>9}{'x real time':>13}{'MB':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("normal", "doorway", "low_obstacles", "calib_ground", "calib_profile"):
            world = load_world(WORLDS / f"{name}.yaml")
            out = Path(tmp) / f"{name}.mcap"
            t0 = time.perf_counter()
            result = simulate(world, out, seed=0)
            wall = time.perf_counter() - t0
            size = out.stat().st_size / 1e6
            print(
                f"{name:<16}{result.duration_s:>8.1f}{wall:>9.2f}"
                f"{result.duration_s / wall:>13.1f}{size:>7.2f}"
            )


if __name__ == "__main__":
    main()
