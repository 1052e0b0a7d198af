"""Benchmark: the planner's solvers on office, maze and cave grids, beside a Nav2-style planner.

For grids of 256, 512, 1024 and 2048 cells a side (5 cm cells, a robot of radius 0.2 m and a
safe distance of 0.5 m, as in ``occfuse plan``'s defaults) it builds

* an *office*: corridors 2 m wide, rows of 5 x 4.5 m rooms with 1 m doors, tables in the rooms;
* a *maze*: a perfect maze of 0.8 m pitch with 0.2 m walls (0.2 m of free corridor for the
  robot's centre once the walls are grown by its radius);
* a *cave*: a game-like map in the manner of Moving AI's ``den520d`` (which cannot be
  downloaded here, so it is generated): caves grown by a cellular automaton on a 256 x 256
  map, each map cell 8 x 8 grid cells (0.4 m), the largest open region kept,

plans from one corner to the opposite one and prints wall time, peak memory, whether a path
was found (from connectivity) and whether the paper's rule ``U(start) > 0`` would say so, the
path (waypoints, length, minimum and mean clearance at the waypoints' cells, cells added by
search after a stall), the
solver's iterations and the smallest U, for ``exact``, ``fast`` and the paper's Gauss-Seidel
(``paper-gs``, vectorised, iterations = grid size), and for the peer:

``peer``
    what a Nav2 user would run: a cost-aware Dijkstra (scikit-image's ``MCP_Geometric``, 8
    neighbours, a development extra) on an inflation cost map as Nav2's inflation layer and
    NavFn make it: lethal within the robot radius, beyond it ``50 + 0.8 · 252 ·
    exp(-3 (d - r))`` out to the inflation radius 0.55 m, then the neutral 50 (scaled by 1/50).

Each run is a child process, so that its peak memory (ru_maxrss) is its own. After each grid
it prints the ratios to the peer: time (target: ``exact`` <= 3, ``fast`` <= 1) and minimum
and mean clearance (target: >= 1). Measures and prints; never fails on time.

``--start-at F`` puts the start F of the way from the goal to the far corner, and
``--path-only`` solves only as far as the path needs (``occfuse plan`` without ``--potential``;
the "min log10 U" column then covers the solved cells only).

Run: ``PYTHONPATH=. python bench/plan.py [--sizes 256 512 1024 2048] [--solvers exact fast
paper-gs peer] [--kinds office maze cave] [--gs-max 1024] [--start-at 1.0] [--path-only]``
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


def cave(n: int, seed: int = 0) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    """A game-like cave map (in the manner of Moving AI's den520d), n x n cells.

    A map of ``n / 8`` cells a side (256 at n = 2048; cellular automaton: 45 % walls at random,
    then five rounds of "wall if at least 5 of the 3 x 3 cells are walls"), each map cell 8 x 8
    grid cells (0.4 m), the border walled; start and goal in the largest region the robot can
    use, near two opposite corners.
    """
    from scipy import ndimage

    k = 8
    m = max(n // k, 8)
    rng = np.random.default_rng(seed)
    wall = rng.random((m, m)) < 0.45
    for _ in range(5):
        count = ndimage.uniform_filter(wall.astype(np.float64), 3, mode="constant", cval=1) * 9
        wall = count >= 4.5
    wall[0], wall[-1], wall[:, 0], wall[:, -1] = True, True, True, True
    occ = np.kron(wall, np.ones((k, k), bool))[:n, :n].astype(np.float32)
    usable = ndimage.distance_transform_edt(occ < 0.5) * RES > 0.5
    labels, count = ndimage.label(usable)
    biggest = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    cells = np.argwhere(labels == biggest)
    start = cells[int(np.argmin(cells.sum(axis=1)))]
    goal = cells[int(np.argmax(cells.sum(axis=1)))]
    return occ, (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))


MAPS = {"office": office, "maze": maze, "cave": cave}

# Nav2's defaults: inflation_radius 0.55 m, cost_scaling_factor 3.0 /m; NavFn's neutral cost
# 50 and cost factor 0.8 on the costmap's 0..252
INFLATION_M, SCALING, NEUTRAL, FACTOR = 0.55, 3.0, 50.0, 0.8


def peer_plan(
    occ: np.ndarray, start: tuple[int, int], goal: tuple[int, int], radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """The Nav2-style plan: Dijkstra on an inflation cost map; (path cells, clearance map)."""
    from scipy import ndimage
    from skimage.graph import MCP_Geometric

    obstacles = occ >= 0.35  # occupied and unknown, as the planner's default
    clearance = ndimage.distance_transform_edt(~obstacles) * RES
    inflation = FACTOR * 252.0 * np.exp(-SCALING * (clearance - radius))
    cost = 1.0 + np.where(clearance <= INFLATION_M, inflation, 0.0) / NEUTRAL
    cost[clearance <= radius + 1e-9 * RES] = np.inf
    mcp = MCP_Geometric(cost, fully_connected=True)
    mcp.find_costs([start], [goal])
    return np.asarray(mcp.traceback(goal)), clearance


def _free_near(occ: np.ndarray, cell: tuple[int, int]) -> tuple[int, int]:
    """The cell nearest ``cell`` at least 0.5 m from every obstacle."""
    from scipy import ndimage

    far = ndimage.distance_transform_edt(occ < 0.5) * RES >= 0.5
    cand = np.argwhere(far)
    k = int(np.argmin(np.abs(cand - np.asarray(cell)).sum(axis=1)))
    return int(cand[k, 0]), int(cand[k, 1])


def _length(path: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum() * RES) if len(path) > 1 else 0.0


def _run(
    kind: str, n: int, solver: str, safe: float, queue: mp.Queue, where: float, full: bool
) -> None:
    occ, start, goal = MAPS[kind](n)
    if where < 1.0:  # the start that share of the way from the goal to the far corner
        (sr, sc), (gr, gc) = start, goal
        start = _free_near(occ, (int(gr + where * (sr - gr)), int(gc + where * (sc - gc))))
    if solver == "peer":
        t = time.perf_counter()
        path, clear_map = peer_plan(occ, start, goal, PlanParams().robot_radius_m)
        wall = time.perf_counter() - t
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
        clear = clear_map[path[:, 0], path[:, 1]]
        ok = bool(tuple(path[-1]) == goal)
        queue.put((wall, peak, ok, ok, len(path), _length(path), clear.min(), clear.mean()))
        queue.put((0, 0, np.nan))
        return
    t = time.perf_counter()
    params = PlanParams(solver=solver, safe_distance_m=safe)
    result = plan(occ, RES, start, goal, params, full_field=full)
    wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    lu = result.log_potential
    low = float(lu[np.isfinite(lu)].min()) / np.log(10)
    rule = bool(np.isfinite(lu[start]))  # the paper's rule: a path iff U(start) > 0
    path = result.point_cells  # the cell of each waypoint (half a cell apart, along the gradient)
    clear = result.grid.clearance_m[path[:, 0], path[:, 1]] if len(path) else np.array([np.nan])
    queue.put(
        (wall, peak, result.found, rule, len(path), result.length_m, clear.min(), clear.mean())
    )
    queue.put((result.completed_steps, result.iterations, low))


def run_one(
    kind: str, n: int, solver: str, safe: float = 0.5, where: float = 1.0, full: bool = True
) -> tuple:
    """One plan in a child process: (wall, peak GB, found, U(s)>0, cells, length, min and mean
    clearance, search cells, iterations, min log10 U). ``where``: the start's share of the way
    from the goal to the far corner; ``full``: the whole field (else only what the path needs)."""
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_run, args=(kind, n, solver, safe, queue, where, full))
    proc.start()
    out = queue.get() + queue.get()
    proc.join()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 512, 1024, 2048])
    ap.add_argument("--kinds", nargs="+", default=list(MAPS), choices=list(MAPS))
    ap.add_argument("--solvers", nargs="+", default=["peer", "exact", "fast", "paper-gs"])
    ap.add_argument("--gs-max", type=int, default=2048, help="largest size to run paper-gs on")
    ap.add_argument("--safe-distance", type=float, default=0.5, help="m; 0 for eq. 25")
    ap.add_argument(
        "--start-at",
        type=float,
        default=1.0,
        help="the start's share of the way from the goal to the far corner (1: the corner)",
    )
    ap.add_argument(
        "--path-only",
        action="store_true",
        help="solve only as far as the path needs (occfuse plan without --potential)",
    )
    args = ap.parse_args()
    print(
        f"{'grid':>12} {'solver':>9} {'time s':>8} {'peak GB':>8} {'found':>6} {'U(s)>0':>6} "
        f"{'points':>7} {'length m':>9} {'min cl m':>8} {'mean cl':>8} {'search':>6} "
        f"{'iters':>6} {'min log10 U':>12}"
    )
    for kind in args.kinds:
        for n in args.sizes:
            rows = {}
            for solver in args.solvers:
                if solver == "paper-gs" and n > args.gs_max:
                    continue
                out = run_one(
                    kind, n, solver, args.safe_distance, args.start_at, not args.path_only
                )
                rows[solver] = out
                wall, peak, found, rule, cells, length, clear, mean, search, iters, low = out
                print(
                    f"{kind + ' ' + str(n):>12} {solver:>9} {wall:8.2f} {peak:8.2f} "
                    f"{found!s:>6} {rule!s:>6} {cells:7d} {length:9.1f} {clear:8.3f} "
                    f"{mean:8.3f} {search:6d} {iters:6d} {low:12.1f}",
                    flush=True,
                )
            if "peer" in rows:
                p = rows["peer"]
                for solver, out in rows.items():
                    if solver != "peer":
                        print(
                            f"{'':>12} {solver:>9} / peer: time {out[0] / p[0]:.2f}, "
                            f"min clearance {out[6] / p[6]:.2f}, mean clearance "
                            f"{out[7] / p[7]:.2f}",
                            flush=True,
                        )


if __name__ == "__main__":
    main()
