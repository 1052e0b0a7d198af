"""README's performance table: occfuse beside what a user would otherwise run, in one run.

Prints a markdown table (task, occfuse, peer, ratio) from the other benchmarks' own functions:

* ``plan``: ``exact`` and ``fast`` on the 2048 x 2048 office and cave maps of ``bench/plan.py``
  against its Nav2-style peer (scikit-image's ``MCP_Geometric`` on an inflation cost map), time
  and the path's minimum and mean clearance;
* ``fuse``: each rule on two 2000 x 2000 grids (the tiled sample grids of ``bench/fuse.py``)
  against the same rule as a plain numpy float32 expression, and ``occfuse fuse A.npz B.npz``
  against ``np.load`` + the numpy rule + ``np.savez_compressed``;
* ``build-grid``: the peak resident memory of ``occfuse build-grid --sensor laser`` at 1 cm on a
  simulated 5-minute office log, against the issue's bound (the grid's own arrays x 1.5 +
  60 MB).

Takes several minutes (the 2048 ``exact`` plans dominate, and simulating the log). Measures and
prints; never fails on time.

    PYTHONPATH=. python bench/table.py [--size 2048] [--repeat 3] [--skip plan fuse build]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import fuse as fuse_bench
import numpy as np
import plan as plan_bench
from timing import best_of

ROOT = Path(__file__).resolve().parents[1]


def _row(task: str, ours: str, peer: str, ratio: float) -> str:
    return f"| {task} | {ours} | {peer} | {ratio:.2f} |"


def plan_rows(size: int) -> list[str]:
    """Time and clearance of ``exact`` and ``fast`` against the Nav2-style peer."""
    rows = []
    for kind in ("office", "cave"):
        peer = plan_bench.run_one(kind, size, "peer")
        for solver in ("exact", "fast"):
            out = plan_bench.run_one(kind, size, solver)
            task = f"plan {kind} {size}², `{solver}`"
            rows.append(
                _row(f"{task}: time", f"{out[0]:.2f} s", f"{peer[0]:.2f} s", out[0] / peer[0])
            )
            for name, i in (("min", 6), ("mean", 7)):
                rows.append(
                    _row(
                        f"{task}: {name} clearance",
                        f"{out[i]:.2f} m",
                        f"{peer[i]:.2f} m",
                        out[i] / peer[i],
                    )
                )
    return rows


def fuse_rows(size: int, repeat: int) -> list[str]:
    """Each rule and the file-to-file stage against numpy."""
    from occfuse.core.fusion.rules import FUSION_RULES
    from occfuse.core.grid import Grid, GridSpec
    from occfuse.io.grids import save_grid
    from occfuse.stages.fuse import FusionOptions, fuse_to_files
    from occfuse.stages.outputs import GridOutputs

    sonar, laser = fuse_bench.sample_grids(size)
    rows = []
    for name, rule in FUSION_RULES.items():
        ours = best_of(lambda r=rule: r([sonar, laser], threshold=0.75, acc=2), repeat)
        peer = best_of(lambda n=name: fuse_bench.NUMPY_RULES[n](sonar, laser), repeat)
        task = f"fuse rule `{name}`, 2 x {size}² (numpy float32)"
        rows.append(_row(task, f"{ours * 1e3:.0f} ms", f"{peer * 1e3:.0f} ms", ours / peer))
    spec = GridSpec((0.0, 0.0), 0.05, sonar.shape)
    with tempfile.TemporaryDirectory() as tmp:
        a, b, out, peer_out = (Path(tmp) / f for f in ("a.npz", "b.npz", "f.npz", "p.npz"))
        save_grid(Grid(sonar, spec, meta={"sensors": ["sonar"]}), a)
        save_grid(Grid(laser, spec, meta={"sensors": ["laser"]}), b)
        for name in FUSION_RULES:
            ours = best_of(
                lambda m=name: fuse_to_files(
                    [a, b], GridOutputs(out, overwrite=True), FusionOptions(method=m)
                ),
                repeat,
            )
            peer = best_of(lambda n=name: fuse_bench.numpy_file_to_file(n, a, b, peer_out), repeat)
            task = f"`fuse A.npz B.npz --method {name}` (np.load + rule + savez_compressed)"
            rows.append(_row(task, f"{ours * 1e3:.0f} ms", f"{peer * 1e3:.0f} ms", ours / peer))
    return rows


def build_rows() -> list[str]:
    """Peak memory of build-grid at 1 cm on a 5-minute log against the bound."""
    import long_log

    from occfuse.stages.simulate import simulate_file

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        log = folder / "long_5min.mcap"
        simulate_file(long_log.world_file(folder, 5.0), log, 0, True)
        config = folder / "fine.yaml"
        config.write_text("grid:\n  resolution: 0.01\n")
        out = folder / "g.npz"
        command = ["/usr/bin/time", "-f", "%M", sys.executable, "-m", "occfuse", "build-grid"]
        command += [str(log), "--sensor", "laser", "-c", str(config), "-o", str(out)]
        proc = subprocess.run(
            command,
            capture_output=True,
            text=True,
            cwd=ROOT,
            env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
            check=True,
        )
        peak_mb = int(proc.stderr.strip().splitlines()[-1]) * 1024 / 1e6
        with np.load(out) as data:
            grid_mb = data["occupancy"].nbytes / 1e6
            shape = data["occupancy"].shape
    bound = grid_mb * 1.5 + 60.0
    task = (
        f"`build-grid --sensor laser` at 1 cm, 5 min log ({shape[1]} x {shape[0]} cells, "
        f"grid {grid_mb:.0f} MB): peak memory (bound: grid x 1.5 + 60 MB)"
    )
    return [_row(task, f"{peak_mb:.0f} MB", f"{bound:.0f} MB", peak_mb / bound)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=2048, help="plan maps' side in cells")
    ap.add_argument("--fuse-size", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip", nargs="*", default=[], choices=["plan", "fuse", "build"])
    args = ap.parse_args()
    print("| task | occfuse | peer | ratio |")
    print("|---|---|---|---|")
    if "plan" not in args.skip:
        print("\n".join(plan_rows(args.size)), flush=True)
    if "fuse" not in args.skip:
        print("\n".join(fuse_rows(args.fuse_size, args.repeat)), flush=True)
    if "build" not in args.skip:
        print("\n".join(build_rows()), flush=True)


if __name__ == "__main__":
    main()
