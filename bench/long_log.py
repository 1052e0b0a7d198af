"""Long logs: build-grid's peak memory and speed on 5, 20 and 60 minutes of driving.

Targets (issue: Long logs): for each sensor, peak RSS within 20 % across the three lengths (it
must not grow with the log), and laser+sonar at least 20x faster than real time.

The world is the office (``configs/worlds/office.yaml``) with a loop through both rooms repeated
for the whole drive; laser 10 Hz, sonar ring 10 Hz, camera 5 Hz. Each build (laser, sonar,
camera with the simulator's true camera, laser+sonar in one grid, at the default 5 cm) runs in a
fresh Python process, so the peak resident set (``VmHWM`` of ``/proc/self/status``, read by the
child as it exits) is that build's own; ``base`` is the child's peak after its imports, before
the build. Wall time is the build alone (no interpreter start). Simulating the 60-minute log
takes a couple of minutes and some 300 MB of disk (a temporary folder, or ``--keep DIR``).
Prints figures; never fails on time.

    python bench/long_log.py [--minutes 5 20 60] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from occfuse.stages.simulate import simulate_file  # noqa: E402

OFFICE = ROOT / "configs" / "worlds" / "office.yaml"
#: one loop (about 100 s at 0.3 m/s): the lower room, up through the door, round the upper room
#: clear of the cabinet and the desk, back down and round the low boxes' west side
LOOP = [
    [4.8, 0.9],
    [5.3, 2.5],
    [4.6, 3.6],
    [3.0, 3.7],
    [3.0, 5.3],
    [4.8, 5.6],
    [5.2, 7.3],
    [3.5, 7.7],
    [1.4, 7.4],
    [1.3, 5.4],
    [3.0, 5.2],
    [3.0, 3.7],
    [1.0, 3.3],
    [0.8, 1.6],
    [1.0, 1.0],
]
RUNS = {
    "laser": ["laser"],
    "sonar": ["sonar"],
    "camera": ["camera"],
    "laser+sonar": ["laser", "sonar"],
}

CHILD = r"""
import json, sys, time

def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0  # kB -> MiB

from occfuse.stages.build_grid import CameraInputs, build_grid
log, sensors, camera = sys.argv[1], sys.argv[2].split(","), sys.argv[3]
base = hwm()
t0 = time.perf_counter()
result = build_grid(log, sensors, camera=CameraInputs(camera) if "camera" in sensors else None)
wall = time.perf_counter() - t0
health = {k: v.as_dict() for k, v in result.health.items()}
print(json.dumps({"wall": wall, "base_mib": base, "peak_mib": hwm(), "health": health,
                  "shape": list(result.grid.spec.shape)}))
"""


def world_file(folder: Path, minutes: float) -> Path:
    """A world file: the office, the loop repeated for ``minutes``, the issue's sensor rates."""
    seconds = minutes * 60.0
    doc = {
        "extends": str(OFFICE),
        "name": f"long_{minutes:g}min",
        "robot": {
            "start": [1.0, 1.0, 0.0],
            "waypoints": LOOP * math.ceil(seconds / 60.0),
            "duration": seconds,
        },
        "sensors": {"laser": {"rate": 10.0}, "sonar": {"rate": 10.0}, "camera": {"rate": 5.0}},
    }
    path = folder / f"long_{minutes:g}min.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def build_in_child(log: Path, sensors: list[str]) -> dict:
    """Run one build in a fresh interpreter; its figures as a dict."""
    camera = str(log.with_suffix("")) + ".truth.yaml"
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(log), ",".join(sensors), camera],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"build of {sensors} on {log} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, nargs="+", default=[5.0, 20.0, 60.0])
    ap.add_argument("--keep", type=Path, help="write the logs here and keep them")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        peaks: dict[str, list[float]] = {k: [] for k in RUNS}
        print(
            f"{'log':>7} {'run':<12}{'wall s':>9}{'x real':>9}{'peak MiB':>10}{'base MiB':>10}"
            f"{'messages':>10}"
        )
        for minutes in args.minutes:
            log = folder / f"long_{minutes:g}min.mcap"
            if not log.exists():
                t0 = time.perf_counter()
                res = simulate_file(world_file(folder, minutes), log, 0, True)
                wall = time.perf_counter() - t0
                print(
                    f"{minutes:>5g} m {'simulate':<12}{wall:>9.1f}{res.duration_s / wall:>9.1f}"
                    f"{'':>10}{'':>10}{sum(res.counts.values()):>10}   "
                    f"{log.stat().st_size / 1e6:.0f} MB"
                )
            for name, sensors in RUNS.items():
                r = build_in_child(log, sensors)
                messages = sum(h["messages"] for h in r["health"].values())
                peaks[name].append(r["peak_mib"])
                print(
                    f"{minutes:>5g} m {name:<12}{r['wall']:>9.1f}"
                    f"{minutes * 60.0 / r['wall']:>9.1f}{r['peak_mib']:>10.1f}"
                    f"{r['base_mib']:>10.1f}{messages:>10}",
                    flush=True,
                )
        print("\npeak RSS, max / min across lengths (target <= 1.20); laser+sonar target >= 20x")
        for name, values in peaks.items():
            print(
                f"  {name:<12}{max(values) / min(values):>6.3f}   "
                + "  ".join(f"{v:.1f}" for v in values)
            )


if __name__ == "__main__":
    main()
