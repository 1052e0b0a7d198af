"""Path planning on an occupancy grid with a harmonic potential field (Section IV of the paper).

Preprocessing (Section IV-A). Cells with ``P > occupied`` are obstacles; cells between the
thresholds are unknown and count as obstacles unless ``unknown="free"``. Obstacles are grown by
the robot's radius: a cell is blocked when its centre lies within ``robot_radius_m`` of an
obstacle cell's centre, which is the configuration space of a disc robot planned as a point (the
paper says "erosion by the diameter"; pass the diameter as the radius for that reading). The
safe-distance softening of eq. 26, ``M_{k+1} = max(M_k, max_{3x3} M_k - step)`` with
``step = cellsize / safedistance``, converges to ``M' = max(0, 1 - step · d)`` with ``d`` the
chessboard distance to the nearest blocked cell: one distance transform, no iteration.

Potential (eq. 22-25, 27). ``U = 0`` on blocked cells and outside the grid (eq. 23; the area
beyond the grid is not grown or softened), ``U(goal) = 1`` (eq. 24) and in every other free cell
``U = (1 - M') / 4 · (sum of the four neighbours)`` (eq. 27, the fixed point of its
Gauss-Seidel form); with ``safe_distance_m = 0``, ``M' = 0`` on free cells and this is the
harmonic eq. 25. ``1 - M' >= step > 0`` on free cells, so the system is a symmetric M-matrix
and U > 0 exactly on the goal's 4-connected component. Solvers (:data:`SOLVERS`):

``exact``
    The true solution of those equations, as ``ln U`` with unlimited range. The converged field
    decays exponentially along corridors and underflows float64 on real maps, so it is computed
    in windows along the distance from the goal: each window is a sparse direct solve with its
    known boundary values rescaled to 1e300 (per connected piece), the cells beyond it set to
    0; a cell is accepted only where a bound from the maximum principle shows that the
    truncation changes it by less than 1e-12 relative, and where its value is far from
    underflow (above 1e-250 in the window's scale). Rejected cells are solved again in the next
    window. The result satisfies the equations to about 1e-12 relative in every cell, however
    small U is (a 2048 maze reaches U ~ 1e-83500).
``fast``
    ``exact`` on a tube of cells around the path planned (by ``exact``) on a grid of blocks of
    ``k x k`` cells, at most 256 blocks a side. The field is the exact one of that smaller
    domain (U = 0 outside the tube), so it is still a harmonic navigation function; it differs
    from ``exact`` away from the route.
``paper-gs``
    The paper's Gauss-Seidel iteration (red-black order, vectorised) from ``U = 0`` with as many
    iterations as the grid's longer side. It underflows and stops short on long corridors; the
    result then carries a warning.

Existence is decided exactly, by the 4-connected components of free cells (the stencil's
connectivity), never from ``U(start) == 0``. The path climbs by strict ascent to the 8-neighbour
of largest U (diagonal steps only past two free cells, no corner cutting); if it stalls on a
plateau it is completed by a breadth-first search to the nearest cell of higher U, so it always
reaches the goal. This module is pure: numpy and scipy only.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse import csgraph
from scipy.sparse.linalg import splu

from occfuse.core.grid import GridSpec
from occfuse.errors import UsageError

Cell = tuple[int, int]

OCCUPIED = 0.65
FREE = 0.35

_LN_TOP = math.log(1e300)  # the largest boundary value of a window is scaled to this
_FLOOR = 1e-250  # window values below this are not trusted (too near underflow)
_LN_TOL = math.log(1e12)  # accepted cells: truncation error below 1e-12 relative
_TARGET = 1000.0  # nats of decay a window aims to span
_NEW_CELLS = 250_000  # cells a window takes on at most (besides those left from the last one)
_COARSE_SIDE = 256  # fast: blocks a side of the coarse grid, at most
_TUBE = 6  # fast: half-width of the tube around the coarse path, in blocks
_FOUR_CONN = ndimage.generate_binary_structure(2, 1)


@dataclass(frozen=True)
class PlanParams:
    """Planner parameters (lengths in metres, probabilities of occupancy)."""

    robot_radius_m: float = 0.2
    safe_distance_m: float = 0.5
    occupied: float = OCCUPIED
    free: float = FREE
    unknown: Literal["obstacle", "free"] = "obstacle"
    solver: str = "exact"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.robot_radius_m) and self.robot_radius_m >= 0):
            raise UsageError(f"robot radius must be >= 0 m, got {self.robot_radius_m}")
        if not (math.isfinite(self.safe_distance_m) and self.safe_distance_m >= 0):
            raise UsageError(f"safe distance must be >= 0 m, got {self.safe_distance_m}")
        if not 0.0 <= self.free <= self.occupied <= 1.0:
            raise UsageError(f"need 0 <= free {self.free} <= occupied {self.occupied} <= 1")
        if self.unknown not in ("obstacle", "free"):
            raise UsageError(f"unknown must be 'obstacle' or 'free', got {self.unknown!r}")
        if self.solver not in SOLVERS:
            raise UsageError(f"no solver {self.solver!r}", hint=f"use one of {', '.join(SOLVERS)}")


@dataclass(frozen=True)
class PlanningGrid:
    """The grid as the planner sees it; arrays are (rows, cols) like the occupancy grid.

    Attributes
    ----------
    obstacles
        bool, thresholded obstacles (unknown cells included by default), before growing.
    blocked
        bool, obstacles grown by the robot radius (the configuration-space obstacles).
    softened
        float64 ``M'`` of eq. 26 in [0, 1]; 1 on blocked cells, 0 everywhere without softening.
    clearance_m
        float64 distance (m) from each cell's centre to the nearest obstacle cell's centre
        (``inf`` when the grid has none).
    """

    obstacles: NDArray[np.bool_]
    blocked: NDArray[np.bool_]
    softened: NDArray[np.float64]
    clearance_m: NDArray[np.float64]

    @property
    def free(self) -> NDArray[np.bool_]:
        """Cells the robot's centre may occupy."""
        return ~self.blocked

    @property
    def factor(self) -> NDArray[np.float64]:
        """``1 - M'`` on free cells, 0 on blocked ones: the coefficient of eq. 27."""
        return np.where(self.blocked, 0.0, 1.0 - self.softened)


@dataclass(frozen=True)
class Field:
    """What a solver returns: ``ln U`` (``-inf`` where U = 0), its iterations and warnings."""

    log_u: NDArray[np.float64]
    iterations: int
    warnings: tuple[str, ...] = ()


Solver = Callable[[NDArray[np.bool_], NDArray[np.float64], Cell, Cell], Field]
"""``solver(free, factor, goal, start) -> Field``; see :func:`solve_exact`."""


@dataclass(frozen=True)
class Plan:
    """A planning result.

    Attributes
    ----------
    found
        Whether start and goal are connected (then ``path`` runs from start to goal).
    path
        (n, 2) int64 cells (row, col), start first; empty when not found.
    log_potential
        (rows, cols) float64 ``ln U`` with ``U(goal) = 1``; ``-inf`` where U = 0.
    grid
        The preprocessed grid the plan was made on.
    completed_steps
        Cells the walk added by search after stalling (0 when pure ascent reached the goal).
    """

    found: bool
    start: Cell
    goal: Cell
    path: NDArray[np.int64]
    log_potential: NDArray[np.float64]
    grid: PlanningGrid
    params: PlanParams
    resolution_m: float
    iterations: int
    completed_steps: int
    warnings: tuple[str, ...]

    @property
    def length_m(self) -> float:
        """Length of the path (sum of its straight and diagonal steps) in metres."""
        if len(self.path) < 2:
            return 0.0
        steps = np.hypot(*np.diff(self.path, axis=0).T)
        return float(steps.sum() * self.resolution_m)

    @property
    def min_clearance_m(self) -> float:
        """Smallest distance from a path cell to an obstacle cell (centres), in metres."""
        if len(self.path) == 0:
            return math.nan
        return float(self.grid.clearance_m[self.path[:, 0], self.path[:, 1]].min())


# --- preprocessing ----------------------------------------------------------------------------


def prepare(
    occupancy: NDArray[np.floating], resolution_m: float, params: PlanParams
) -> PlanningGrid:
    """Threshold, grow by the robot radius and soften (eq. 26) an occupancy grid."""
    p = np.asarray(occupancy, dtype=np.float64)
    obstacles = p > params.occupied
    if params.unknown == "obstacle":
        obstacles |= p >= params.free
    if obstacles.any():
        clearance = ndimage.distance_transform_edt(~obstacles) * resolution_m
    else:
        clearance = np.full(p.shape, np.inf)
    blocked = clearance <= params.robot_radius_m + 1e-9 * resolution_m
    return PlanningGrid(
        obstacles, blocked, soften(blocked, resolution_m, params.safe_distance_m), clearance
    )


def soften(
    blocked: NDArray[np.bool_], resolution_m: float, safe_distance_m: float
) -> NDArray[np.float64]:
    """Eq. 26 run to convergence in one pass: ``M' = max(0, 1 - step · chessboard distance)``.

    The grey dilation by a 3x3 square minus ``step`` reaches, after k iterations, every cell
    within chessboard distance k of a blocked cell with ``1 - k · step``; the fixed point is the
    chessboard distance transform scaled. ``safe_distance_m = 0`` gives ``M' = M`` (no softening).
    """
    if safe_distance_m <= 0 or not blocked.any():
        return blocked.astype(np.float64)
    step = resolution_m / safe_distance_m
    dist = ndimage.distance_transform_cdt(~blocked, metric="chessboard")
    return np.clip(1.0 - step * dist, 0.0, 1.0)


# --- the linear system, on a padded grid -----------------------------------------------------


class _Lattice:
    """Flat indexing of a grid padded by one blocked cell on each side (the U = 0 border)."""

    def __init__(self, free: NDArray[np.bool_], factor: NDArray[np.float64]) -> None:
        rows, cols = free.shape
        self.shape = (rows, cols)
        self.stride = cols + 2
        fac = np.pad(np.where(free, factor, 0.0), 1).ravel()
        self.free = fac > 0
        self.diag = np.zeros(self.free.size)
        self.diag[self.free] = 4.0 / fac[self.free]
        self.offsets = (1, -1, self.stride, -self.stride)
        # boundary values are scaled to at most 4 e^ln_top; LU intermediates stay below
        # diag * 4 e^ln_top < 1e305 (no overflow, however small 1 - M' is)
        self.ln_top = _LN_TOP - math.log(max(1.0, float(self.diag.max(initial=4.0)) / 4.0))

    def flat(self, cell: Cell) -> int:
        return (cell[0] + 1) * self.stride + cell[1] + 1

    def unpad(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        rows, cols = self.shape
        return values.reshape(rows + 2, cols + 2)[1:-1, 1:-1].copy()

    def graph(self, cells: NDArray[np.int64], local: NDArray[np.int64]) -> sp.csr_matrix:
        """The 4-neighbour adjacency among ``cells`` (``local`` maps flat index -> position)."""
        rows, cols = [], []
        for off in self.offsets[::2]:
            nb = local[cells + off]
            keep = nb >= 0
            rows.append(np.flatnonzero(keep))
            cols.append(nb[keep])
        r, c = np.concatenate(rows), np.concatenate(cols)
        n = len(cells)
        return sp.csr_matrix((np.ones(2 * len(r)), (np.r_[r, c], np.r_[c, r])), shape=(n, n))


def components(free: NDArray[np.bool_]) -> NDArray[np.int32]:
    """Labels of the 4-connected components of free cells (0 on blocked cells)."""
    labels, _ = ndimage.label(free, structure=_FOUR_CONN)
    return labels


def _geodesic(
    lat: _Lattice, inside: NDArray[np.bool_], source: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Cells of ``inside`` (flat, padded) and their 4-connected step distance from ``source``."""
    cells = np.flatnonzero(inside)
    local = np.full(inside.size, -1, dtype=np.int64)
    local[cells] = np.arange(len(cells))
    dist = csgraph.shortest_path(
        lat.graph(cells, local), unweighted=True, indices=int(local[source])
    )
    return cells, dist.astype(np.int64)


# --- the exact solver --------------------------------------------------------------------------


@dataclass
class _State:
    """Values known so far: ``accepted`` cells carry their exact ``log_u``."""

    lat: _Lattice
    inside: NDArray[np.bool_]  # the goal's component (flat, padded)
    log_u: NDArray[np.float64]
    accepted: NDArray[np.bool_]
    local: NDArray[np.int64]


def _assemble(
    st: _State, cells: NDArray[np.int64]
) -> tuple[sp.csc_matrix, NDArray[np.float64], NDArray[np.float64]]:
    """Matrix, boundary values (rescaled per component) and outside-neighbour counts."""
    n = len(cells)
    st.local[cells] = np.arange(n)
    pos = np.arange(n)
    rows, cols, b_rows, b_log = [pos], [pos], [], []
    outer = np.zeros(n)
    for off in st.lat.offsets:
        nb = cells + off
        ln = st.local[nb]
        inner = ln >= 0
        rows.append(pos[inner])
        cols.append(ln[inner])
        known = st.accepted[nb]
        b_rows.append(pos[known])
        b_log.append(st.log_u[nb[known]])
        outer += st.inside[nb] & ~known & ~inner
    st.local[cells] = -1
    r, c = np.concatenate(rows), np.concatenate(cols)
    vals = np.full(len(r), -1.0)
    vals[:n] = st.lat.diag[cells]
    matrix = sp.csc_matrix((vals, (r, c)), shape=(n, n))
    br, bl = np.concatenate(b_rows), np.concatenate(b_log)
    ncomp, label = csgraph.connected_components(matrix, directed=False)
    top = np.full(ncomp, -np.inf)
    np.maximum.at(top, label[br], bl)
    scale = np.where(np.isfinite(top), st.lat.ln_top - top, 0.0)
    rhs = np.bincount(br, weights=np.exp(bl + scale[label[br]]), minlength=n)
    return matrix, np.c_[rhs, outer], scale[label]


def _window(st: _State, cells: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Solve one window, store the cells it settles and return which those are.

    ``v`` solves the window with the cells beyond it (``outer``) at 0, so ``v <= u``; ``h`` is
    the same solve with 1 there. Let ``m`` bound ``u`` beyond the window. Since ``u`` there is at
    most its maximum on the window's edge (maximum principle), ``u <= v + m h`` gives
    ``m <= V / (1 - H)`` with ``V, H`` the maxima of ``v, h`` on the edge, and the truncation
    error of a cell is at most ``m · h``. (No accepted cell borders the cells beyond: the edge
    is never accepted, and the cells beyond a window only shrink from one window to the next.)
    """
    matrix, rhs, scale = _assemble(st, cells)
    lu = splu(
        matrix, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )
    edge = rhs[:, 1] > 0
    sol = lu.solve(rhs if edge.any() else rhs[:, :1])
    v = sol[:, 0]
    with np.errstate(divide="ignore"):
        log_v = np.log(v) - scale
        bound = np.full(len(cells), -np.inf)
        if edge.any():
            h = sol[:, 1]
            big_h = float(h[edge].max())
            log_m = (float(log_v[edge].max()) - math.log1p(-big_h)) if big_h < 1 - 1e-9 else np.inf
            pos = h > 0
            bound[pos] = log_m + np.log(h[pos])
    # edge cells are never accepted, so no accepted cell ever borders the cells beyond a window
    ok = (v >= _FLOOR) & (log_v >= bound + _LN_TOL) & ~edge
    st.log_u[cells[ok]] = log_v[ok]
    st.accepted[cells[ok]] = True
    return ok


def solve_exact(
    free: NDArray[np.bool_],
    factor: NDArray[np.float64],
    goal: Cell,
    start: Cell | None = None,
    domain: NDArray[np.bool_] | None = None,
) -> Field:
    """``ln U`` of the exact solution of eq. 25/27 (see the module docstring).

    Parameters
    ----------
    free
        (rows, cols) bool, cells where U is unknown (the rest and the outside are U = 0).
    factor
        (rows, cols) ``1 - M'`` in (0, 1] on free cells (1 everywhere: harmonic).
    goal
        The cell where U = 1.
    start
        Unused; part of the solver signature.
    domain
        Optional bool mask restricting the free cells further (used by ``fast``).
    """
    lat = _Lattice(free if domain is None else free & domain, factor)
    g = lat.flat(goal)
    labels = components(lat.free.reshape(lat.shape[0] + 2, -1)).ravel()
    inside = labels == labels[g]
    cells, dist = _geodesic(lat, inside, g)
    order = np.argsort(dist, kind="stable")
    cells, dist = cells[order], dist[order]
    st = _State(
        lat,
        inside,
        np.full(inside.size, -np.inf),
        np.zeros(inside.size, bool),
        np.full(inside.size, -1, dtype=np.int64),
    )
    st.log_u[g], st.accepted[g] = 0.0, True
    level_of = np.zeros(inside.size, dtype=np.int64)
    level_of[cells] = dist
    pending = np.empty(0, dtype=np.int64)
    start_at, top_level, span, windows = 1, 1, 32, 0
    while start_at < len(cells) or len(pending):
        stop = _band_end(dist, start_at, top_level + span, max(_NEW_CELLS, 2 * len(pending)))
        window = np.concatenate([pending, cells[start_at:stop]])
        ok = _window(st, window)
        windows += 1
        if not ok.any() and stop == len(cells) == start_at:  # pragma: no cover - a bug
            raise RuntimeError("exact solver: a window with nothing beyond it settled no cell")
        pending = window[~ok]
        top_level = int(dist[stop - 1]) + 1 if stop > start_at else top_level
        span = _next_span(span, level_of[window], st.log_u[window], ok, top_level)
        start_at = stop
    return Field(lat.unpad(st.log_u), windows)


def _band_end(dist: NDArray[np.int64], begin: int, level: int, max_cells: int) -> int:
    """Index after the cells of levels below ``level``, at most ``max_cells`` of them."""
    if begin >= len(dist):
        return begin
    stop = int(np.searchsorted(dist, level, side="left"))
    if stop - begin > max_cells:
        cap_level = int(dist[begin + max_cells])
        stop = int(np.searchsorted(dist, max(cap_level, int(dist[begin]) + 1), side="left"))
    return max(stop, begin + 1)


def _next_span(
    span: int,
    level: NDArray[np.int64],
    log_u: NDArray[np.float64],
    ok: NDArray[np.bool_],
    top_level: int,
) -> int:
    """Levels the next window should add so that it spans about ``_TARGET`` nats of decay."""
    if not ok.any():
        return 2 * span
    lv, lu = level[ok], log_u[ok]
    lo, hi = int(lv.min()), int(lv.max())
    if hi <= lo:
        return 2 * span
    rate = (lu[lv == lo].max() - lu[lv == hi].max()) / (hi - lo)
    if rate <= 0:
        return 2 * span
    wanted = int(_TARGET / rate) - (top_level - hi - 1)
    return int(np.clip(wanted, 4, 4 * span))


# --- the walk ----------------------------------------------------------------------------------


def ascend(
    log_u: NDArray[np.float64], free: NDArray[np.bool_], start: Cell, goal: Cell
) -> tuple[NDArray[np.int64], int]:
    """The path from ``start`` to ``goal`` by strict ascent of ``log_u``, completed if it stalls.

    Each step goes to the free 8-neighbour of largest ``U`` if that is larger than the current
    cell's (a diagonal step only when both cells beside it are free). Where no neighbour is
    larger (a plateau, or U = 0 from an unconverged field), a breadth-first search over free
    4-neighbours leads to the nearest cell of larger U (or the goal). Values strictly increase
    from one ascent step or search to the next, so the walk ends at the goal whenever the two
    are 4-connected.

    Returns
    -------
    path
        (n, 2) int64 cells, start first and goal last.
    completed
        Number of cells added by search.
    """
    stride = free.shape[1] + 2
    lu = np.pad(log_u, 1, constant_values=-np.inf).ravel()
    fr = np.pad(free, 1).ravel()
    succ = _successors(lu, fr, stride)
    s, g = (start[0] + 1) * stride + start[1] + 1, (goal[0] + 1) * stride + goal[1] + 1
    path, completed, cur = [s], 0, s
    lists: tuple[list[float], list[bool]] | None = None
    while cur != g:
        nxt = int(succ[cur])
        if nxt >= 0:
            path.append(nxt)
            cur = nxt
            continue
        if lists is None:
            lists = (lu.tolist(), fr.tolist())
        segment = _search_up(lists[0], lists[1], stride, cur, g)
        path.extend(segment)
        completed += len(segment)
        cur = segment[-1]
    flat = np.asarray(path, dtype=np.int64)
    return np.c_[flat // stride - 1, flat % stride - 1], completed


def _successors(lu: NDArray[np.float64], fr: NDArray[np.bool_], stride: int) -> NDArray[np.int64]:
    """For every free cell the 8-neighbour of strictly largest value, or -1."""
    idx = np.flatnonzero(fr)
    best, succ = lu[idx].copy(), np.full(lu.size, -1, dtype=np.int64)
    arg = np.full(len(idx), -1, dtype=np.int64)
    moves: list[tuple[int, tuple[int, int] | None]] = [(o, None) for o in (1, -1, stride, -stride)]
    moves += [(dr + dc, (dr, dc)) for dr in (stride, -stride) for dc in (1, -1)]
    for off, sides in moves:
        nb = idx + off
        val = np.where(fr[nb], lu[nb], -np.inf)
        if sides is not None:
            val[~(fr[idx + sides[0]] & fr[idx + sides[1]])] = -np.inf
        better = val > best
        best[better], arg[better] = val[better], nb[better]
    succ[idx] = arg
    return succ


def _search_up(lu: list[float], fr: list[bool], stride: int, cur: int, goal: int) -> list[int]:
    """Breadth-first path (without ``cur``) to the nearest free cell above ``lu[cur]``."""
    level, parent = lu[cur], {cur: -1}
    queue = deque([cur])
    while queue:
        c = queue.popleft()
        for nb in (c + 1, c - 1, c + stride, c - stride):
            if fr[nb] and nb not in parent:
                parent[nb] = c
                if lu[nb] > level or nb == goal:
                    out = [nb]
                    while parent[out[-1]] != cur:
                        out.append(parent[out[-1]])
                    return out[::-1]
                queue.append(nb)
    raise ValueError("goal not reachable from the stalled cell")  # pragma: no cover


# --- planning ------------------------------------------------------------------------------------


def cell_of(spec: GridSpec, xy: tuple[float, float], name: str) -> Cell:
    """The cell (row, col) holding world point ``xy``; a :class:`UsageError` outside the grid."""
    row, col = (int(v) for v in spec.world_to_cell(xy[0], xy[1]))
    if not bool(spec.contains(row, col)):
        raise UsageError(
            f"{name} ({xy[0]:g}, {xy[1]:g}) m is cell [{row}, {col}], outside the "
            f"grid of {spec.shape[0]}x{spec.shape[1]} cells covering "
            f"x {spec.extent[0]:g}..{spec.extent[2]:g} m, "
            f"y {spec.extent[1]:g}..{spec.extent[3]:g} m"
        )
    return row, col


def _check_cell(name: str, cell: Cell, grid: PlanningGrid, params: PlanParams) -> None:
    """A :class:`UsageError` naming ``cell`` if it is outside the grid or not free."""
    rows, cols = grid.blocked.shape
    r, c = cell
    if not (0 <= r < rows and 0 <= c < cols):
        raise UsageError(f"{name} cell [{r}, {c}] is outside the grid of {rows}x{cols} cells")
    if grid.obstacles[r, c]:
        raise UsageError(
            f"{name} cell [{r}, {c}] is an obstacle (or unknown, planned as one)",
            hint="choose a free cell, or pass --unknown free",
        )
    if grid.blocked[r, c]:
        raise UsageError(
            f"{name} cell [{r}, {c}] is {grid.clearance_m[r, c]:.3g} m from an "
            f"obstacle, inside it grown by the robot radius "
            f"{params.robot_radius_m:g} m",
            hint="choose a cell farther from it",
        )


def plan(
    occupancy: NDArray[np.floating],
    resolution_m: float,
    start: Cell,
    goal: Cell,
    params: PlanParams | None = None,
) -> Plan:
    """Plan a path on an occupancy grid from cell ``start`` to cell ``goal`` (Section IV).

    Raises
    ------
    UsageError
        Start or goal outside the grid or inside a grown obstacle (the message names the cell).
    """
    params = params or PlanParams()
    grid = prepare(occupancy, resolution_m, params)
    start, goal = (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))
    _check_cell("start", start, grid, params)
    _check_cell("goal", goal, grid, params)
    field = SOLVERS[params.solver](grid.free, grid.factor, goal, start)
    labels = components(grid.free)
    found = bool(labels[start] == labels[goal])
    path, completed = (
        ascend(field.log_u, grid.free, start, goal)
        if found
        else (np.empty((0, 2), dtype=np.int64), 0)
    )
    notes = field.warnings
    if completed:
        notes += (
            f"{params.solver}: the ascent stalled; {completed} cells of the path were "
            "completed by search",
        )
    return Plan(
        found,
        start,
        goal,
        path,
        field.log_u,
        grid,
        params,
        float(resolution_m),
        field.iterations,
        completed,
        notes,
    )


# --- the other solvers -------------------------------------------------------------------------


def solve_fast(
    free: NDArray[np.bool_], factor: NDArray[np.float64], goal: Cell, start: Cell
) -> Field:
    """``exact`` on a tube of cells around the path planned on a coarser grid.

    The coarse grid has blocks of ``k x k`` cells (at most ``_COARSE_SIDE`` blocks a side), a
    block free when any of its cells is free (so that no connection is lost) with the largest
    ``1 - M'`` of its cells. The coarse path, widened by ``_TUBE`` blocks (more, until start
    and goal are connected in it), is the domain of the fine exact solve; U = 0 outside it.
    """
    k = math.ceil(max(free.shape) / _COARSE_SIDE)
    labels = components(free)
    if k == 1 or labels[goal] != labels[start] or goal == start:
        return solve_exact(free, factor, goal)
    mine = labels == labels[goal]
    cfree, cfactor = _coarsen(mine, factor, k)
    cgoal, cstart = (goal[0] // k, goal[1] // k), (start[0] // k, start[1] // k)
    coarse = solve_exact(cfree, cfactor, cgoal)
    cpath, _ = ascend(coarse.log_u, cfree, cstart, cgoal)
    on_path = np.zeros(cfree.shape, bool)
    on_path[cpath[:, 0], cpath[:, 1]] = True
    near = ndimage.distance_transform_edt(~on_path)
    width = _TUBE
    while width < max(cfree.shape):
        tube = np.repeat(np.repeat(near <= width, k, axis=0), k, axis=1)
        domain = tube[: free.shape[0], : free.shape[1]] & mine
        lab = components(domain)
        if lab[start] == lab[goal]:
            fine = solve_exact(free, factor, goal, domain=domain)
            return Field(fine.log_u, coarse.iterations + fine.iterations)
        width *= 2
    return solve_exact(free, factor, goal)


def _coarsen(
    free: NDArray[np.bool_], factor: NDArray[np.float64], k: int
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Blocks of ``k x k`` cells: free if any cell is, with the largest factor of their cells."""
    rows, cols = free.shape
    shape = (-(-rows // k), k, -(-cols // k), k)
    f = np.zeros((shape[0] * k, shape[2] * k), bool)
    f[:rows, :cols] = free
    fa = np.zeros(f.shape)
    fa[:rows, :cols] = np.where(free, factor, 0.0)
    return np.asarray(f.reshape(shape).any(axis=(1, 3))), fa.reshape(shape).max(axis=(1, 3))


def solve_paper_gs(
    free: NDArray[np.bool_], factor: NDArray[np.float64], goal: Cell, start: Cell
) -> Field:
    """The paper's Gauss-Seidel (eq. 25/27) from U = 0, iterations = the grid's longer side.

    Red-black order: every cell of one colour depends only on cells of the other, so a
    half-sweep is four strided array updates. The paper's iteration count is kept on purpose;
    the field it gives is not converged on long corridors, and underflows on longer ones.
    """
    rows, cols = free.shape
    iterations = max(rows, cols)
    u = np.zeros((rows + 2, cols + 2))
    coef = np.zeros_like(u)
    coef[1:-1, 1:-1] = np.where(free, factor, 0.0) / 4.0
    gr, gc = goal[0] + 1, goal[1] + 1
    coef[gr, gc] = 0.0
    u[gr, gc] = 1.0
    parts = [(a, b) for a in (1, 2) for b in (1, 2)]
    red = [(a, b) for a, b in parts if (a + b) % 2 == 0]
    black = [(a, b) for a, b in parts if (a + b) % 2 == 1]
    for _ in range(iterations):
        for colour in (red, black):
            for a, b in colour:
                _gs_update(u, coef, a, b)
            u[gr, gc] = 1.0
    u[gr, gc] = 1.0
    with np.errstate(divide="ignore"):
        log_u = np.log(u[1:-1, 1:-1])
    notes: tuple[str, ...] = ()
    if not np.isfinite(log_u[start]) and components(free)[start] == components(free)[goal]:
        notes = (
            f"paper-gs: U(start) = 0 after {iterations} Gauss-Seidel iterations, so the "
            "paper's rule reports no path where one exists; the path was completed by "
            "search (use --solver exact)",
        )
    return Field(log_u, iterations, notes)


def _gs_update(u: NDArray[np.float64], coef: NDArray[np.float64], a: int, b: int) -> None:
    """Update the padded cells (a + 2i, b + 2j) of the interior from their four neighbours."""
    rows, cols = u.shape
    ra, cb = slice(a, rows - 1, 2), slice(b, cols - 1, 2)
    acc = u[a - 1 : rows - 2 : 2, cb] + u[a + 1 : rows : 2, cb]
    acc += u[ra, b - 1 : cols - 2 : 2]
    acc += u[ra, b + 1 : cols : 2]
    acc *= coef[ra, cb]
    u[ra, cb] = acc


SOLVERS: dict[str, Solver] = {
    "exact": solve_exact,
    "fast": solve_fast,
    "paper-gs": solve_paper_gs,
}
"""Potential solvers by name; the keys are the CLI's ``--solver`` choices."""
