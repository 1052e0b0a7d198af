"""The whole raw Intel Research Lab log (13,631 scans): import and map, timed.

Target (issue: Real robot logs): import + laser map in under 60 s on this machine.
Needs the raw CARMEN log (``intel.clf.bz2``, the Radish / Freiburg benchmark's), given as the
argument; it is not shipped (``sample_logs/real/`` holds the corrected log, already imported).
Prints figures; never fails on time.

    python bench/real_log.py path/to/intel.clf.bz2
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from occfuse.stages.build_config import BuildConfig, GridSection
from occfuse.stages.build_grid import build_grid
from occfuse.stages.import_carmen import import_carmen_to_files as import_carmen


def main() -> None:
    if len(sys.argv) < 2 or not Path(sys.argv[1]).is_file():
        print("usage: python bench/real_log.py path/to/intel.clf.bz2 (the raw CARMEN log)")
        return
    src = Path(sys.argv[1])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "intel.mcap"
        t0 = time.perf_counter()
        report = import_carmen(src, out)
        t1 = time.perf_counter()
        cfg = BuildConfig(grid=GridSection(resolution=0.05, extent_range=2.0))
        result = build_grid(out, ["laser"], cfg)
        t2 = time.perf_counter()
    scans = report.written.get("/scan", 0)
    print(f"log          {src.name}: {report.lines} lines, {scans} scans")
    print(f"import       {t1 - t0:6.2f} s  ({scans / (t1 - t0):7.0f} scans/s)")
    print(
        f"map (5 cm)   {t2 - t1:6.2f} s  ({scans / (t2 - t1):7.0f} scans/s), "
        f"grid {result.grid.spec.shape[1]} x {result.grid.spec.shape[0]} cells"
    )
    print(f"total        {t2 - t0:6.2f} s   target < 60 s")


if __name__ == "__main__":
    main()
