"""Benchmark: the planner's solvers on office-like and maze-like grids.

For grids of 256, 512, 1024 and 2048 cells a side (5 cm cells, a robot of radius 0.2 m and a
safe distance of 0.5 m, as in ``occfuse plan``'s defaults) it builds

* an *office*: corridors 2 m wide, rows of 5 x 4.5 m rooms with 1 m doors, tables in the rooms;
* a *maze*: a perfect maze of 0.8 m pitch with 0.2 m walls (0.2 m of free corridor for the
  robot's centre once the walls are grown by its radius),

plans from one corner to the opposite one and prints wall time, peak memory, whether a path
was found (from connectivity) and whether the paper's rule ``U(start) > 0`` would say so, the
path (cells, length, clearance, cells added by search after a stall), the solver's iterations
and the smallest U, for
``exact``, ``fast`` and the paper's Gauss-Seidel (``paper-gs``, vectorised, iterations = grid
size) run in the same process. Each solver runs in a child process so that its peak memory
(ru_maxrss) is its own. Measures and prints; never fails on time.

Targets for ``exact``: 512 office <= 3 s, 1024 office <= 10 s, 1024 maze <= 3 s, memory at
2048 <= 4.5 GB; ``fast`` <= 1 s at 1024.

Run: ``PYTHONPATH=. python bench/plan.py [--sizes 256 512 1024 2048] [--solvers exact fast
paper-gs] [--kinds office maze] [--gs-max 1024]``
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import time

import numpy as np

from occfuse.core.planning.planner import PlanParams, plan

RES = 0.05


def office(n: int, seed: int = 0) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    """An office floor of n x n cells: P = 1 walls and tables, P = 0 floor; start and goal."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((n, n), np.float32)
    wall, corridor, room_w, room_d, door = 3, 40, 100, 90, 20
    occ[:wall], occ[-wall:], occ[:, :wall], occ[:, -wall:] = 1, 1, 1, 1
    pitch = corridor + 2 * room_d + 2 * wall
    for band in range(0, n, pitch):  # a corridor with a row of rooms on each side
        for side, top in ((0, band + room_d), (1, band + room_d + wall + corridor)):
            occ[top : top + wall, :] = 1  # the wall between rooms and corridor
            r0, r1 = (band, top) if side == 0 else (top + wall, top + wall + room_d)
            for c in range(0, n, room_w):
                occ[max(r0, 0) : min(r1, n), c : c + wall] = 1
                d = c + room_w // 2 - door // 2 + int(rng.integers(-20, 20))
                occ[top : top + wall, max(d, 0) : max(d + door, 0)] = 0
                for _ in range(2):  # tables
                    tr = int(rng.integers(r0 + 15, max(r0 + 16, r1 - 35)))
                    tc = int(rng.integers(c + 15, c + room_w - 35))
                    occ[tr : min(tr + 18, n), tc : tc + 24] = 1
    for c in (n // 3, 2 * n // 3):  # cross corridors through the room rows
        occ[wall:-wall, c : c + corridor] = 0
    occ[:wall], occ[-wall:], occ[:, :wall], occ[:, -wall:] = 1, 1, 1, 1
    return occ, _free_near(occ, (n // 20, n // 20)), _free_near(occ, (n - n // 20, n - n // 20))


def maze(n: int, seed: int = 0) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    """A perfect maze (iterative depth-first) of 16-cell pitch with 4-cell walls."""
    pitch, wall = 16, 4
    m = n // pitch
    rng = np.random.default_rng(seed)
    occ = np.ones((n, n), np.float32)
    seen = np.zeros((m, m), bool)
    stack, seen[0, 0] = [(0, 0)], True
    carve = lambda r, c: occ.__setitem__(  # noqa: E731
        (slice(r * pitch + wall, (r + 1) * pitch), slice(c * pitch + wall, (c + 1) * pitch)), 0
    )
    carve(0, 0)
    while stack:
        r, c = stack[-1]
        nbrs = [
            (r + dr, c + dc)
            for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0))
            if 0 <= r + dr < m and 0 <= c + dc < m and not seen[r + dr, c + dc]
        ]
        if not nbrs:
            stack.pop()
            continue
        nr, nc = nbrs[int(rng.integers(len(nbrs)))]
        seen[nr, nc] = True
        carve(nr, nc)
        r0, r1 = sorted((r, nr))
        c0, c1 = sorted((c, nc))
        occ[r0 * pitch + wall : (r1 + 1) * pitch, c0 * pitch + wall : (c1 + 1) * pitch] = 0
        stack.append((nr, nc))
    half = wall + (pitch - wall) // 2
    return occ, (half, half), ((m - 1) * pitch + half, (m - 1) * pitch + half)


def _free_near(occ: np.ndarray, cell: tuple[int, int]) -> tuple[int, int]:
    """The cell nearest ``cell`` at least 0.5 m from every obstacle."""
    from scipy import ndimage

    far = ndimage.distance_transform_edt(occ < 0.5) * RES >= 0.5
    cand = np.argwhere(far)
    k = int(np.argmin(np.abs(cand - np.asarray(cell)).sum(axis=1)))
    return int(cand[k, 0]), int(cand[k, 1])


def _run(kind: str, n: int, solver: str, safe: float, queue: mp.Queue) -> None:
    occ, start, goal = (office if kind == "office" else maze)(n)
    t = time.perf_counter()
    result = plan(occ, RES, start, goal, PlanParams(solver=solver, safe_distance_m=safe))
    wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    lu = result.log_potential
    low = float(lu[np.isfinite(lu)].min()) / np.log(10)
    rule = bool(np.isfinite(lu[start]))  # the paper's rule: a path iff U(start) > 0
    queue.put(
        (
            wall,
            peak,
            result.found,
            rule,
            len(result.path),
            result.length_m,
            result.min_clearance_m,
            result.completed_steps,
            result.iterations,
            low,
        )
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 512, 1024, 2048])
    ap.add_argument("--kinds", nargs="+", default=["office", "maze"])
    ap.add_argument("--solvers", nargs="+", default=["exact", "fast", "paper-gs"])
    ap.add_argument("--gs-max", type=int, default=2048, help="largest size to run paper-gs on")
    ap.add_argument("--safe-distance", type=float, default=0.5, help="m; 0 for eq. 25")
    args = ap.parse_args()
    print(
        f"{'grid':>12} {'solver':>9} {'time s':>8} {'peak GB':>8} {'found':>6} {'U(s)>0':>6} "
        f"{'cells':>7} {'length m':>9} {'clear m':>8} {'search':>6} {'iters':>6} "
        f"{'min log10 U':>12}"
    )
    ctx = mp.get_context("fork")
    for kind in args.kinds:
        for n in args.sizes:
            for solver in args.solvers:
                if solver == "paper-gs" and n > args.gs_max:
                    continue
                queue = ctx.Queue()
                proc = ctx.Process(target=_run, args=(kind, n, solver, args.safe_distance, queue))
                proc.start()
                out = queue.get()
                proc.join()
                wall, peak, found, rule, cells, length, clear, search, iters, low = out
                print(
                    f"{kind + ' ' + str(n):>12} {solver:>9} {wall:8.2f} {peak:8.2f} "
                    f"{found!s:>6} {rule!s:>6} {cells:7d} {length:9.1f} {clear:8.3f} "
                    f"{search:6d} {iters:6d} {low:12.1f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
