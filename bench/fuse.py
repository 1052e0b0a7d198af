"""Benchmark: fusing two 2000 x 2000 grids with every rule, in memory and file to file.

Two pairs of 2000 x 2000 grids (a sonar-like and a laser-like one each):

``samples``
    the filtered sonar and laser grids of ``sample_logs/doorway.mcap`` (built first, not
    timed), tiled: real values, real compressibility;
``noise``
    walls and free space plus i.i.d. noise on every sonar cell: the worst case for the
    compressed ``.npz`` writer, which then dominates the stage.

For each pair it prints the best of ``--repeat`` wall times for

* each rule of ``FUSION_RULES`` on the arrays (``two-grid``, ``two-grid-acc``,
  ``occfuse-evidence``; ``acc`` = 2 cells, a 5 x 5 window), beside the peer: the same rule
  written as a plain numpy float32 expression (``scipy.ndimage.maximum_filter`` for eq. 20),
  and the ratio (target: at most 1.3);
* the whole ``occfuse fuse A.npz B.npz --method M -o F.npz`` stage (load, hash, align, fuse,
  write the compressed .npz) for the same methods, beside the peer: ``np.load`` of both
  files, the numpy rule and ``np.savez_compressed`` of the same keys (zlib's default level 6;
  occfuse deflates grids of a million cells or more at level 1, so both output sizes are
  printed), and the ratio (target: at most 1.3),

and, from a log (``--log``, default ``sample_logs/doorway.mcap``), ``fuse LOG --sensors
sonar,laser --method two-grid-filtered-acc`` as it was (each source grid built on its own: the
log opened, read and hashed once per source, the laser map built twice) and as it is (every
source in one pass, the filter's laser map the laser source's own grid), with the log opens,
reads and hashes each made, and a check that both give the same fused grid.

Measures and prints; never fails on time.

Run: ``PYTHONPATH=. python bench/fuse.py [--size N] [--repeat R]``
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from timing import best_of

from occfuse.core.fusion.rules import FUSION_RULES
from occfuse.core.grid import Grid, GridSpec
from occfuse.io.grids import save_grid
from occfuse.stages.fuse import FusionOptions, fuse_to_files
from occfuse.stages.outputs import GridOutputs

ROOT = Path(__file__).resolve().parents[1]
METHOD_OF_RULE = {
    "two-grid": "two-grid",
    "two-grid-acc": "two-grid-acc",
    "occfuse-evidence": "occfuse-evidence",
}


def sample_grids(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The doorway log's filtered sonar and laser grids, tiled to n x n cells."""
    from occfuse.stages.build_grid import build_grid

    log = Path(__file__).resolve().parents[1] / "sample_logs" / "doorway.mcap"
    sonar = build_grid(log, ["sonar"], None, filter_sonar=True).grid.occupancy
    laser = build_grid(log, ["laser"], None).grid.occupancy

    def tile(a: np.ndarray) -> np.ndarray:
        reps = (-(-n // a.shape[0]), -(-n // a.shape[1]))
        return np.ascontiguousarray(np.tile(a, reps)[:n, :n])

    return tile(sonar), tile(laser)


def noise_grids(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A sonar-like (noisy everywhere) and a laser-like (sharp) grid of n x n cells."""
    rng = np.random.default_rng(seed)
    laser = np.full((n, n), 0.03, np.float32)
    laser[:, :: max(n // 20, 2)] = 0.98  # walls
    laser[: n // 10] = 0.5  # unseen
    sonar = np.clip(laser + rng.normal(0.0, 0.15, (n, n)), 0.0, 1.0).astype(np.float32)
    sonar[n // 2 : n // 2 + 40, n // 3 : n // 3 + 40] = 0.97  # a low obstacle
    return sonar, laser


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--grids", choices=["samples", "noise", "both"], default="both")
    parser.add_argument("--log", type=Path, default=ROOT / "sample_logs" / "doorway.mcap")
    args = parser.parse_args()
    bench_log(args.log, args.repeat)
    kinds = ["samples", "noise"] if args.grids == "both" else [args.grids]
    for kind in kinds:
        make = sample_grids if kind == "samples" else noise_grids
        bench(kind, *make(args.size), args.repeat)


def _separately(log: Path) -> np.ndarray:
    """The former ``fuse LOG``: each source grid built by its own build_grid, then fused."""
    from occfuse.core.fusion.combine import fuse_grids
    from occfuse.core.fusion.methods import METHODS, FusionSection, rule_params, sources_for
    from occfuse.stages.build_grid import build_grid

    method = METHODS["two-grid-filtered-acc"]
    sources = sources_for(method, ["sonar", "laser"])
    grids = [build_grid(log, s.sensors, None, s.filter_sonar).grid for s in sources]
    params = rule_params(method, FusionSection())
    assert method.rule is not None
    return fuse_grids(grids, [s.name for s in sources], method.rule, params)[0].occupancy


def _together(log: Path) -> np.ndarray:
    from occfuse.stages.fuse import fuse_log

    return fuse_log(log, ["sonar", "laser"], "two-grid-filtered-acc").grid.occupancy


def _counting(fn: Callable[[Path], np.ndarray], log: Path) -> tuple[np.ndarray, dict[str, int]]:
    """``fn(log)`` and how often it opened, read (one pass over the log) and hashed the log."""
    import occfuse.io.hashing
    import occfuse.io.logs

    counts = {"opens": 0, "reads": 0, "hashes": 0}
    reader, read, sha = occfuse.io.logs.LogReader, occfuse.io.logs.LogReader.read, None
    init = reader.__init__

    def counted_init(self: Any, *a: Any, **k: Any) -> None:
        counts["opens"] += 1
        init(self, *a, **k)

    def counted_read(self: Any, *a: Any, **k: Any) -> Any:
        counts["reads"] += 1
        return read(self, *a, **k)

    import occfuse.stages.build_grid as bg
    import occfuse.stages.fuse as fu

    sha = occfuse.io.hashing.file_sha256

    def counted_sha(path: Any) -> str:
        counts["hashes"] += 1
        return sha(path)

    saved = (bg.file_sha256, fu.file_sha256)
    reader.__init__, reader.read = counted_init, counted_read  # type: ignore[method-assign]
    bg.file_sha256 = fu.file_sha256 = counted_sha
    try:
        return fn(log), counts
    finally:
        reader.__init__, reader.read = init, read  # type: ignore[method-assign]
        bg.file_sha256, fu.file_sha256 = saved


def bench_log(log: Path, repeat: int) -> None:
    """``fuse LOG`` as it was and as it is: time, passes over the log, same result."""
    print(f"fuse {log.name} --sensors sonar,laser --method two-grid-filtered-acc, best of {repeat}")
    before, n_before = _counting(_separately, log)
    after, n_after = _counting(_together, log)
    same = bool(np.array_equal(before, after))
    t_before = best_of(lambda: _separately(log), repeat)
    t_after = best_of(lambda: _together(log), repeat)
    for name, t, n in (("before", t_before, n_before), ("after", t_after, n_after)):
        counts = ", ".join(f"{v} {k}" for k, v in n.items())
        print(f"  {name:6s} {t * 1e3:8.1f} ms  ({counts})")
    print(f"  after / before {t_after / t_before:.2f}; same fused grid: {same}")


# --- the peer: each rule as one would write it in plain numpy, float32 throughout -----------

T, ACC, T_S = 0.75, 2, 0.9


def np_modify(p: np.ndarray, t: float = T) -> np.ndarray:
    """Eq. 18 in float32."""
    stretched = np.minimum((p + np.float32(t - 1.0)) / np.float32(2.0 * t - 1.0), 1.0)
    return np.where(p > t, np.float32(1.0), np.where(p >= 0.5, stretched, p))


def np_bayes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Eq. 19 in float32, 1 where 0 / 0."""
    num = a * b
    den = num + (1.0 - a) * (1.0 - b)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / den, np.float32(1.0))


def np_near(p: np.ndarray) -> np.ndarray:
    """Eq. 20's test."""
    from scipy import ndimage

    return ndimage.maximum_filter(p, size=2 * ACC + 1, mode="nearest") > T


NUMPY_RULES: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "two-grid": lambda s, las: np_bayes(np_modify(s), np_modify(las)),
    "two-grid-acc": lambda s, las: np.where(
        np_near(s), np_bayes(np_modify(s), np_modify(las)), las
    ),
    "occfuse-evidence": lambda s, las: np.where(
        np_near(las), np_modify(las), np_bayes(np_modify(s, T_S), np_modify(las))
    ),
}


def numpy_file_to_file(rule: str, a: Path, b: Path, out: Path) -> None:
    """The peer of the stage: ``np.load`` both, the numpy rule, ``np.savez_compressed``."""
    with np.load(a) as da, np.load(b) as db:
        fused = NUMPY_RULES[rule](da["occupancy"], db["occupancy"])
        keys = {k: da[k] for k in ("resolution", "origin", "frame_id", "meta")}
    np.savez_compressed(out, occupancy=fused, **keys)


def bench(kind: str, sonar: np.ndarray, laser: np.ndarray, repeat: int) -> None:
    """Print the timings of every rule and stage on one pair of grids, beside numpy's."""
    rows, cols = sonar.shape
    print(f"{kind}: 2 x {rows} x {cols} float32, best of {repeat}")
    print(f"  {'':5s} {'':18s} {'occfuse':>10s} {'numpy':>10s} {'ratio':>6s}")
    for name, rule in FUSION_RULES.items():
        secs = best_of(lambda rule=rule: rule([sonar, laser], threshold=T, acc=ACC), repeat)
        peer = best_of(lambda name=name: NUMPY_RULES[name](sonar, laser), repeat)
        print(f"  rule  {name:18s} {secs * 1e3:7.1f} ms {peer * 1e3:7.1f} ms {secs / peer:6.2f}")
    spec = GridSpec((0.0, 0.0), 0.05, sonar.shape)
    with tempfile.TemporaryDirectory() as tmp:
        a, b, out = Path(tmp) / "a.npz", Path(tmp) / "b.npz", Path(tmp) / "f.npz"
        save_grid(Grid(sonar, spec, meta={"sensors": ["sonar"]}), a)
        save_grid(Grid(laser, spec, meta={"sensors": ["laser"]}), b)
        peer_out = Path(tmp) / "peer.npz"
        for rule, method in METHOD_OF_RULE.items():
            secs = best_of(
                lambda m=method: fuse_to_files(
                    [a, b], GridOutputs(out, overwrite=True), FusionOptions(method=m)
                ),
                repeat,
            )
            peer = best_of(lambda r=rule: numpy_file_to_file(r, a, b, peer_out), repeat)
            size, peer_size = out.stat().st_size / 1e6, peer_out.stat().st_size / 1e6
            print(
                f"  stage {method:18s} {secs * 1e3:7.1f} ms {peer * 1e3:7.1f} ms "
                f"{secs / peer:6.2f}  (output {size:.1f} MB, numpy's {peer_size:.1f} MB)"
            )


if __name__ == "__main__":
    main()
