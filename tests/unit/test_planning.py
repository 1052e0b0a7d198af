"""Planning (occfuse.core.planning): preprocessing, the exact field, existence and the walk.

The grids are built here: straight and serpentine corridors of width 3-12 longer than the
length ``250 (w + 1)`` after which the harmonic field underflows float64, small mazes, a room
with boxes, and the sample logs' pattern grids.
"""

from __future__ import annotations

import ast
import inspect
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from scipy.sparse.linalg import spsolve

from occfuse.core import planning
from occfuse.core.planning.ascent import ascend
from occfuse.core.planning.harmonic import solve_exact
from occfuse.core.planning.obstacles import components, prepare, soften
from occfuse.core.planning.planner import Plan, PlanParams, plan
from occfuse.core.planning.solvers import SOLVERS, solve_paper_gs
from occfuse.errors import UsageError
from occfuse.io.grids import load_grid

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
CELLS = PlanParams(robot_radius_m=0.0, safe_distance_m=0.0)  # resolution 1: lengths in cells
SOFT = PlanParams(robot_radius_m=0.0, safe_distance_m=3.0)  # eq. 27 over 3 cells
SOFTEST = PlanParams(robot_radius_m=0.0, safe_distance_m=200.0)  # 1 - M' down to 0.005


# --- grids -------------------------------------------------------------------------------------


def corridor(w: int, length: int) -> np.ndarray:
    """Occupancy of a straight corridor w cells wide, ``length`` long, walled all round."""
    occ = np.ones((w + 2, length + 2), np.float32)
    occ[1:-1, 1:-1] = 0
    return occ


def serpentine(w: int, lane: int, lanes: int) -> np.ndarray:
    """A corridor w wide folded into ``lanes`` lanes of ``lane`` cells, walls 1 cell thick."""
    rows = lanes * (w + 1) + 1
    occ = np.ones((rows, lane + 2 * w + 2), np.float32)
    for k in range(lanes):
        r = 1 + k * (w + 1)
        occ[r : r + w, w + 1 : w + 1 + lane] = 0
        if k + 1 < lanes:  # the bend to the next lane, at alternating ends
            c = w + 1 + lane if k % 2 == 0 else 1
            occ[r : r + 2 * w + 1, c : c + w] = 0
    return occ


def maze(m: int, w: int = 3, seed: int = 0) -> np.ndarray:
    """A perfect maze of m x m rooms, corridors w wide, walls 1 cell (depth-first carving)."""
    rng = np.random.default_rng(seed)
    pitch = w + 1
    occ = np.ones((m * pitch + 1, m * pitch + 1), np.float32)
    seen = np.zeros((m, m), bool)
    stack, seen[0, 0] = [(0, 0)], True
    occ[1 : 1 + w, 1 : 1 + w] = 0
    while stack:
        r, c = stack[-1]
        nbrs = [
            (r + a, c + b)
            for a, b in ((0, 1), (1, 0), (0, -1), (-1, 0))
            if 0 <= r + a < m and 0 <= c + b < m and not seen[r + a, c + b]
        ]
        if not nbrs:
            stack.pop()
            continue
        nr, nc = nbrs[int(rng.integers(len(nbrs)))]
        seen[nr, nc] = True
        r0, c0 = min(r, nr) * pitch + 1, min(c, nc) * pitch + 1
        occ[r0 : max(r, nr) * pitch + 1 + w, c0 : max(c, nc) * pitch + 1 + w] = 0
        stack.append((nr, nc))
    return occ


def room_with_boxes(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    occ = np.zeros((50, 70), np.float32)
    for _ in range(14):
        r, c = rng.integers(0, 46), rng.integers(0, 66)
        occ[r : r + rng.integers(1, 6), c : c + rng.integers(1, 6)] = 1
    occ[25, 35] = 0
    return occ


def far_ends(occ: np.ndarray) -> tuple[tuple[int, int], tuple[int, int]]:
    """The free cells nearest the lower-left and upper-right corners."""
    free = np.argwhere(occ < 0.5)
    a = free[np.argmin(free.sum(axis=1))]
    b = free[np.argmax(free.sum(axis=1))]
    return (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))


# --- references and checks ---------------------------------------------------------------------


def reference(free: np.ndarray, factor: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """U of the full linear system (eq. 25/27) by one float64 sparse direct solve, U(goal) = 1."""
    idx = -np.ones(free.shape, np.int64)
    cells = np.argwhere(free)
    n = len(cells)
    idx[free] = np.arange(n)
    pad = np.pad(idx, 1, constant_values=-1)
    g = idx[goal]
    rows, cols = [np.arange(n)], [np.arange(n)]
    vals = [4.0 / factor[free]]
    for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        j = pad[cells[:, 0] + 1 + dr, cells[:, 1] + 1 + dc]
        keep = (j >= 0) & (np.arange(n) != g)
        rows.append(np.arange(n)[keep])
        cols.append(j[keep])
        vals.append(-np.ones(int(keep.sum())))
    a = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tolil()
    a[g, :] = 0
    a[g, g] = 1.0
    b = np.zeros(n)
    b[g] = 1.0
    u = np.zeros(free.shape)
    u[free] = spsolve(a.tocsc(), b)
    return u


def log_residual(log_u: np.ndarray, factor: np.ndarray, goal: tuple[int, int]) -> float:
    """Largest relative residual of eq. 25/27, ``|(1 - M')/4 · sum U(nbr) / U - 1|``, in logs."""
    rows, cols = log_u.shape
    pad = np.pad(log_u, 1, constant_values=-np.inf)
    total = np.zeros(log_u.shape)
    with np.errstate(invalid="ignore"):
        for a, b in ((0, 1), (2, 1), (1, 0), (1, 2)):
            total += np.exp(pad[a : a + rows, b : b + cols] - log_u)
    cells = np.isfinite(log_u)
    cells[goal] = False
    return float(np.abs(total[cells] * factor[cells] / 4.0 - 1.0).max())


def assert_valid_path(result: Plan) -> None:
    """Start to goal, 8-neighbour steps without corner cutting, never in a grown obstacle."""
    path, blocked = result.path, result.grid.blocked
    assert tuple(path[0]) == result.start and tuple(path[-1]) == result.goal
    assert not blocked[path[:, 0], path[:, 1]].any()
    steps = np.diff(path, axis=0)
    assert np.abs(steps).max() == 1 and (np.abs(steps).sum(axis=1) > 0).all()
    diag = np.abs(steps).sum(axis=1) == 2
    a, s = path[:-1][diag], steps[diag]
    assert not blocked[a[:, 0] + s[:, 0], a[:, 1]].any()
    assert not blocked[a[:, 0], a[:, 1] + s[:, 1]].any()


# --- the core stays pure ------------------------------------------------------------------------


def test_planning_imports_only_numpy_scipy_and_the_core() -> None:
    names: set[str] = set()
    for path in Path(inspect.getfile(planning)).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        names |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    names -= {name for name in names if name.startswith("occfuse.core.planning")}
    allowed = {
        "__future__",
        "math",
        "collections",
        "collections.abc",
        "dataclasses",
        "typing",
        "numpy",
        "numpy.typing",
        "scipy",
        "scipy.sparse",
        "scipy.sparse.linalg",
        "scipy.ndimage",
        "scipy.sparse.csgraph",
        "occfuse.core.grid",
        "occfuse.errors",
    }
    assert names <= allowed, names - allowed


def test_the_package_itself_imports_nothing() -> None:
    """``occfuse.core.planning`` holds the CLI's constants: importing it must stay cheap."""
    tree = ast.parse(Path(inspect.getfile(planning)).read_text())
    assert not [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]


def test_solver_table_has_one_signature() -> None:
    assert list(SOLVERS) == ["exact", "fast", "paper-gs"]
    assert tuple(SOLVERS) == planning.SOLVERS  # the light names of the --solver choices
    for fn in SOLVERS.values():
        assert list(inspect.signature(fn).parameters)[:4] == ["free", "factor", "goal", "start"]


# --- preprocessing ----------------------------------------------------------------------------


def test_softening_is_eq26_run_to_convergence() -> None:
    rng = np.random.default_rng(1)
    blocked = rng.random((40, 50)) < 0.03
    step = 0.05 / 0.3
    m = blocked.astype(float)
    while True:  # eq. 26 as printed, iterated
        nxt = np.maximum(m, ndimage.grey_dilation(m, size=(3, 3), mode="constant") - step)
        if np.array_equal(nxt, m):
            break
        m = nxt
    np.testing.assert_allclose(soften(blocked, 0.05, 0.3), np.clip(m, 0, 1), atol=1e-12)
    assert np.array_equal(soften(blocked, 0.05, 0.0), blocked.astype(float))


def test_growing_by_radius_and_unknown_cells() -> None:
    occ = np.zeros((41, 41), np.float32)
    occ[20, 20] = 1.0
    occ[2, 2] = 0.5  # unknown
    occ[5, 30] = 0.6  # unknown, below the 0.65 threshold
    grid = prepare(occ, 0.05, PlanParams(robot_radius_m=0.2))
    rr, cc = np.mgrid[:41, :41]
    disc = np.hypot(rr - 20, cc - 20) <= 4.0
    assert np.array_equal(grid.blocked[10:31, 10:31], disc[10:31, 10:31])
    assert grid.obstacles[2, 2] and grid.obstacles[5, 30]
    free_unknown = prepare(occ, 0.05, PlanParams(unknown="free"))
    assert not free_unknown.obstacles[2, 2] and not free_unknown.obstacles[5, 30]
    assert prepare(occ, 0.05, PlanParams(occupied=0.55, unknown="free")).obstacles[5, 30]
    # the same radius in metres at another resolution: the same disc in metres
    assert prepare(occ, 0.1, PlanParams(robot_radius_m=0.2)).blocked[20, 22]
    assert not prepare(occ, 0.1, PlanParams(robot_radius_m=0.2)).blocked[20, 23]


# --- the exact field ----------------------------------------------------------------------------


@pytest.mark.parametrize("params", [CELLS, SOFT, SOFTEST], ids=["eq25", "eq27", "eq27-wide"])
@pytest.mark.parametrize("kind", ["room", "maze", "corridor"])
def test_exact_agrees_with_a_full_solve(kind: str, params: PlanParams) -> None:
    occ = {"room": room_with_boxes(), "maze": maze(12), "corridor": corridor(4, 700)}[kind]
    grid = prepare(occ, 1.0, params)
    goal = (25, 35) if kind == "room" else far_ends(occ)[0]
    field = solve_exact(grid.free, grid.factor, goal)
    u = reference(grid.free, grid.factor, goal)
    assert not np.isnan(field.log_u).any()
    inside = components(grid.free) == components(grid.free)[goal]
    assert np.isfinite(field.log_u[inside]).all()  # no underflow, U > 0 on the component
    assert np.isneginf(field.log_u[~inside]).all()  # U = 0 exactly elsewhere
    trusted = u > 1e-300
    assert trusted.sum() > 100
    with np.errstate(divide="ignore"):
        assert np.abs(np.log(u[trusted]) - field.log_u[trusted]).max() < 1e-6
    assert log_residual(field.log_u, grid.factor, goal) < 1e-9


@pytest.mark.parametrize("w", [3, 7, 12])
def test_exact_field_decays_at_the_corridor_rate_far_below_underflow(w: int) -> None:
    """Along a corridor the field is the lowest mode: U ~ exp(-a x), cosh a = 2 - cos(pi/(w+1))."""
    length = 250 * (w + 1) + 100
    grid = prepare(corridor(w, length), 1.0, CELLS)
    goal = (1 + w // 2, 1)
    field = solve_exact(grid.free, grid.factor, goal)
    a = math.acosh(2.0 - math.cos(math.pi / (w + 1)))
    line = field.log_u[1 + w // 2, 1:-1]
    assert line[-1] / math.log(10) < -300  # far beyond float64's range
    middle = np.diff(line[length // 4 : 3 * length // 4])
    np.testing.assert_allclose(middle, -a, rtol=1e-9)
    assert log_residual(field.log_u, grid.factor, goal) < 1e-9


def test_paper_gs_stays_below_the_exact_field_and_nonnegative() -> None:
    grid = prepare(room_with_boxes(), 1.0, SOFT)
    goal, start = (25, 35), (2, 2)
    gs = solve_paper_gs(grid.free, grid.factor, goal, start)
    ex = solve_exact(grid.free, grid.factor, goal)
    assert not np.isnan(gs.log_u).any()  # log of U >= 0: no negative values
    assert gs.iterations == 70
    reached = np.isfinite(gs.log_u)
    assert (gs.log_u[reached] <= ex.log_u[reached] + 1e-9).all()  # converges from below


# --- existence and the path ---------------------------------------------------------------------


def _cases() -> list[tuple[str, np.ndarray, tuple[int, int], tuple[int, int]]]:
    out = []
    for w in (3, 12):
        length = 250 * (w + 1) + 50
        occ = corridor(w, length)
        out.append((f"straight-{w}", occ, (1, 1), (w, length)))
        lane = 160 if w == 3 else 400
        lanes = math.ceil(length / lane)
        occ = serpentine(w, lane, lanes)
        top = 1 + (lanes - 1) * (w + 1)
        end = (top + w - 1, w + lane) if lanes % 2 == 1 else (top + w - 1, w + 1)
        out.append((f"serpentine-{w}", occ, (1, w + 1), end))
    occ = maze(24)
    out.append(("maze", occ, *far_ends(occ)))
    return out


CASES = _cases()


def wall_off(occ: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
    """``occ`` with the ring of cells at chessboard distance 2 around ``cell`` made obstacles."""
    out = occ.copy()
    r0, c0 = max(cell[0] - 2, 0), max(cell[1] - 2, 0)
    box = out[r0 : cell[0] + 3, c0 : cell[1] + 3]
    rr, cc = np.indices(box.shape)
    box[np.maximum(np.abs(rr + r0 - cell[0]), np.abs(cc + c0 - cell[1])) == 2] = 1.0
    return out


@pytest.mark.parametrize("params", [CELLS, SOFT], ids=["eq25", "eq27"])
@pytest.mark.parametrize(("name", "occ", "start", "goal"), CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("solver", ["exact", "fast"])
def test_a_path_is_found_iff_start_and_goal_are_connected(
    name: str,
    occ: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    params: PlanParams,
    solver: str,
) -> None:
    p = PlanParams(robot_radius_m=0.0, safe_distance_m=params.safe_distance_m, solver=solver)
    result = plan(occ, 1.0, start, goal, p)
    assert result.found
    assert_valid_path(result)
    assert_valid_points(result)
    assert result.completed_steps == 0  # strict ascent all the way: the field is resolved
    if name != "maze":  # beyond the underflow length of the corridor's width
        w = int(name.split("-")[1])
        assert len(result.path) > 250 * (w + 1)
    else:
        assert len(result.path) > 300
    assert np.isfinite(result.log_potential[start])
    for cell in (goal, start):  # cut off one end: no path, and no error
        cut = plan(wall_off(occ, cell), 1.0, start, goal, p)
        assert not cut.found and len(cut.path) == 0
        assert cut.log_potential[start] == -np.inf


@pytest.mark.parametrize("params", [CELLS, SOFT], ids=["eq25", "eq27"])
def test_paper_gs_fails_on_a_long_corridor_and_says_so(params: PlanParams) -> None:
    occ = corridor(3, 250 * 4 + 100)
    start, goal = (1, 1), (3, 250 * 4 + 100)
    p = PlanParams(robot_radius_m=0.0, safe_distance_m=params.safe_distance_m, solver="paper-gs")
    result = plan(occ, 1.0, start, goal, p)
    assert result.found  # existence comes from the components, not from U(start) > 0
    assert_valid_path(result)
    assert_valid_points(result)
    assert result.log_potential[start] == -np.inf  # the paper's field never got there
    assert result.completed_steps > 0
    assert any("U(start) = 0" in w for w in result.warnings)


def test_ascent_is_completed_on_a_plateau() -> None:
    free = np.ones((30, 40), bool)
    free[10:20, 5:35] = False
    flat = np.where(free, -5.0, -np.inf)
    flat[25, 30] = 0.0
    path, completed = ascend(flat, free, (2, 2), (25, 30))
    assert tuple(path[0]) == (2, 2) and tuple(path[-1]) == (25, 30)
    assert completed == len(path) - 1
    assert free[path[:, 0], path[:, 1]].all()


def test_start_equal_to_goal_is_a_one_cell_path() -> None:
    result = plan(room_with_boxes(), 1.0, (25, 35), (25, 35), CELLS)
    assert result.found and result.path.tolist() == [[25, 35]] and result.length_m == 0.0


@pytest.mark.parametrize(
    ("cell", "words"),
    [
        ((60, 3), "outside the grid"),
        ((-1, 3), "outside the grid"),
        ((20, 20), "is an obstacle"),
        ((20, 23), "grown by the robot radius"),
    ],
)
def test_start_or_goal_not_free_is_a_usage_error_naming_the_cell(
    cell: tuple[int, int], words: str
) -> None:
    occ = np.zeros((50, 50), np.float32)
    occ[20, 20] = 1.0
    with pytest.raises(UsageError, match=words) as err:
        plan(occ, 0.05, cell, (45, 45), PlanParams(robot_radius_m=0.2))
    assert f"[{cell[0]}, {cell[1]}]" in str(err.value)
    with pytest.raises(UsageError, match=words):
        plan(occ, 0.05, (45, 45), cell, PlanParams(robot_radius_m=0.2))


def test_bad_parameters_are_usage_errors() -> None:
    with pytest.raises(UsageError, match="solver"):
        PlanParams(solver="sor")
    with pytest.raises(UsageError, match="radius"):
        PlanParams(robot_radius_m=-1)
    with pytest.raises(UsageError, match="free"):
        PlanParams(free=0.8, occupied=0.6)


# --- the sample logs ----------------------------------------------------------------------------


def _pooled(occ: np.ndarray, k: int) -> np.ndarray:
    rows, cols = occ.shape[0] // k * k, occ.shape[1] // k * k
    return occ[:rows, :cols].reshape(rows // k, k, cols // k, k).max(axis=(1, 3))


@pytest.mark.parametrize("name", ["normal", "doorway", "low_obstacles"])
@pytest.mark.parametrize("solver", ["exact", "fast", "paper-gs"])
def test_paths_on_the_pattern_grids_keep_the_robot_radius(name: str, solver: str) -> None:
    grid = load_grid(SAMPLES / f"{name}.pattern.npz")
    spec = grid.spec
    lengths = []
    for k in (1, 2):  # the sample's 5 cm cells and the paper's 10 cm
        occ = _pooled(grid.occupancy, k)
        res = spec.resolution_m * k

        def cell(x: float, y: float, r: float = res) -> tuple[int, int]:
            return int((y - spec.origin_m[1]) // r), int((x - spec.origin_m[0]) // r)

        for a, b in (((1.0, 1.0), (3.0, 7.0)), ((0.7, 3.6), (5.2, 0.8))):
            result = plan(occ, res, cell(*a), cell(*b), PlanParams(solver=solver))
            assert result.found
            assert_valid_path(result)
            assert_valid_points(result)
            assert result.min_clearance_m >= 0.2
            dist = ndimage.distance_transform_edt(occ < 0.5) * res
            assert dist[result.path[:, 0], result.path[:, 1]].min() >= 0.2
            lengths.append(result.length_m)
    if solver != "paper-gs":  # any resolution, nearly the same path
        assert lengths[:2] == pytest.approx(lengths[2:], rel=0.1)


# --- random grids -------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    density=st.floats(0.05, 0.45),
    soft=st.sampled_from([0.0, 2.0]),
    solver=st.sampled_from(list(SOLVERS)),
)
def test_random_grids_path_iff_connected_and_exact_field(
    seed: int, density: float, soft: float, solver: str
) -> None:
    rng = np.random.default_rng(seed)
    occ = (rng.random((24, 31)) < density).astype(np.float32)
    free = np.argwhere(occ < 0.5)
    if len(free) < 2:
        return
    s, g = (tuple(int(v) for v in free[i]) for i in rng.choice(len(free), 2, replace=False))
    p = PlanParams(robot_radius_m=0.0, safe_distance_m=soft, solver=solver)
    result = plan(occ, 1.0, s, g, p)
    lab = components(occ < 0.5)
    assert result.found == (lab[s] == lab[g])
    if result.found:
        assert_valid_path(result)
        assert_valid_points(result)
    if solver == "exact":
        grid = prepare(occ, 1.0, p)
        u = reference(grid.free, grid.factor, g)
        with np.errstate(divide="ignore"):
            ref = np.log(u)
        np.testing.assert_allclose(result.log_potential, ref, atol=1e-9)


@pytest.mark.parametrize("solver", ["exact", "fast", "paper-gs"])
def test_every_solver_reports_progress(solver: str) -> None:
    """``plan(progress=...)``: non-decreasing fractions in (0, 1], ending at 1."""
    occ = np.zeros((300, 300), np.float32)
    occ[0], occ[-1], occ[:, 0], occ[:, -1] = 1, 1, 1, 1
    occ[150, :250] = 1  # a wall with a gap at one end: fast refines a tube around it
    fractions: list[float] = []
    params = PlanParams(solver=solver)
    result = plan(occ, 0.05, (20, 20), (280, 20), params, progress=fractions.append)
    assert result.found
    assert fractions and fractions[-1] == 1.0
    assert all(0.0 < f <= 1.0 for f in fractions)
    assert fractions == sorted(fractions)
    assert len(fractions) >= 2


# --- the path along the gradient ------------------------------------------------------------------


def assert_valid_points(result: Plan) -> None:
    """Start to goal, and every point of every segment between two waypoints in a free cell
    (sampled every 0.02 cells: no segment passes a grown obstacle or cuts its corner)."""
    pts, blocked = result.points, result.grid.blocked
    cells = result.point_cells
    assert tuple(cells[0]) == result.start and tuple(cells[-1]) == result.goal
    np.testing.assert_array_equal(pts[[0, -1]], np.array([result.start, result.goal], float))
    for a, b in itertools.pairwise(pts):
        t = np.linspace(0.0, 1.0, int(np.hypot(*(b - a)) / 0.02) + 2)[:, None]
        on = np.floor(a + t * (b - a) + 0.5).astype(int)
        assert not blocked[on[:, 0], on[:, 1]].any(), (a, b)
    assert np.hypot(*np.diff(pts, axis=0).T).max() <= 1.5 * math.sqrt(2) + 1e-9


def test_the_gradient_path_goes_straight_where_the_cells_cannot() -> None:
    """In an open hall far from its walls the field of a point goal is nearly radial: its
    streamline from a start 30 x 15 cells away is the straight line (33.5 cells), which the
    8-neighbour ascent can only follow in straight and diagonal runs (36.2 cells)."""
    occ = np.zeros((121, 161), np.float32)
    start, goal = (45, 50), (60, 80)
    result = plan(occ, 1.0, start, goal, CELLS)
    assert_valid_points(result)
    line = math.hypot(15, 30)
    assert result.length_m == pytest.approx(line, rel=0.01)
    cells = np.hypot(*np.diff(result.path, axis=0).T).sum()
    assert cells == pytest.approx(15 + 15 * math.sqrt(2), abs=1.0)
    rel = result.points - np.array(start, float)
    off = np.abs(rel[:, 0] * 30 - rel[:, 1] * 15) / line  # distance from the straight line
    assert off.max() < 0.5  # the hall's walls bend the field a little
    assert "gradient" not in " ".join(result.warnings)


def test_the_gradient_path_keeps_the_middle_of_an_oblique_door() -> None:
    """A wall at 45 degrees with a door 9 cells wide, crossed from a corridor's axis: the
    gradient path passes farther from the nearer jamb than the cell path does."""
    n = 80
    occ = np.zeros((n, n), np.float32)
    rr, cc = np.mgrid[0:n, 0:n]
    wall = np.abs(rr + cc - n) <= 1
    door = np.abs(rr - cc) <= 6  # the door's width along the wall: 13 cells / sqrt(2)
    occ[wall & ~door] = 1.0
    params = PlanParams(robot_radius_m=1.0, safe_distance_m=3.0)
    result = plan(occ, 1.0, (10, 40), (70, 40), params)
    assert_valid_points(result)
    clear = result.grid.clearance_m
    by_cells = clear[result.path[:, 0], result.path[:, 1]].min()
    cells = result.point_cells
    assert clear[cells[:, 0], cells[:, 1]].min() > by_cells + 0.5
    assert result.length_m < np.hypot(*np.diff(result.path, axis=0).T).sum()


@pytest.mark.parametrize("kind", ["maze", "boxes", "serpentine"])
def test_the_gradient_path_is_valid_and_the_same_without_the_full_field(
    kind: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every point in a free cell, and the same points whether the field is solved everywhere
    or only as far as the path needs (many windows: the walk reads only U >= U(start))."""
    from occfuse.core.planning import harmonic

    monkeypatch.setattr(harmonic, "_NEW_CELLS", 200)
    occ = {"maze": maze(8), "boxes": room_with_boxes(3), "serpentine": serpentine(3, 30, 5)}[kind]
    start, goal = far_ends(occ)
    middle = tuple(int(v) for v in np.argwhere(occ < 0.5)[len(np.argwhere(occ < 0.5)) // 2])
    for a, b in ((start, goal), (middle, goal), (start, middle)):
        full = plan(occ, 1.0, a, b, CELLS, full_field=True)
        part = plan(occ, 1.0, a, b, CELLS, full_field=False)
        assert_valid_points(full)
        np.testing.assert_array_equal(full.points, part.points)
        assert part.iterations <= full.iterations


def test_the_gradient_path_stays_in_the_solved_field() -> None:
    """A field solved only in a tube (as ``fast``'s, U = 0 beyond it) whose gradient points out
    of it: the walk takes ascent steps at the tube's edge instead of leaving it, and still
    reaches the goal (no fallback to the cells)."""
    from occfuse.core.planning.gradient import gradient_path

    free = np.ones((50, 50), bool)
    rr, cc = np.mgrid[0:50, 0:50]
    tube = ((rr >= 8) & (rr <= 12) & (cc <= 32)) | ((cc >= 28) & (cc <= 32) & (rr >= 8))
    log_u = np.where(tube, -np.hypot(rr - 45, cc - 30), -np.inf)
    cells = np.array([[10, c] for c in range(2, 31)] + [[r, 30] for r in range(11, 46)])
    points, along = gradient_path(log_u, free, cells)
    assert along
    inside = np.floor(points + 0.5).astype(int)
    assert tube[inside[:, 0], inside[:, 1]].all()
    assert tuple(inside[-1]) == (45, 30)


def test_fast_paths_follow_the_gradient() -> None:
    occ = np.kron(room_with_boxes(5), np.ones((6, 6), np.float32))  # 300 x 420: fast coarsens
    start, goal = far_ends(occ)
    result = plan(occ, 1.0, start, goal, PlanParams(robot_radius_m=0.0, solver="fast"))
    assert_valid_points(result)
    assert not any("gradient" in w for w in result.warnings)


def test_the_walk_falls_back_to_the_cells_where_it_stalls() -> None:
    """A field with a false summit beside the route (not a harmonic one): the walk climbs it,
    stalls there, and the path is the ascent's cells."""
    from occfuse.core.planning.gradient import gradient_path

    free = np.ones((20, 20), bool)
    rr, cc = np.mgrid[0:20, 0:20]
    log_u = -np.hypot(rr - 10, cc - 18) + 6.0 * np.exp(-(np.hypot(rr - 10, cc - 6) ** 2) / 4)
    cells = np.array([[10, c] for c in range(2, 19)])
    points, along = gradient_path(log_u, free, cells)
    assert not along
    np.testing.assert_array_equal(points, cells.astype(float))


def test_cells_paths_are_the_ascent_and_the_kind_is_checked() -> None:
    occ = room_with_boxes(1)
    start, goal = far_ends(occ)
    result = plan(occ, 1.0, start, goal, PlanParams(robot_radius_m=0.0, path="cells"))
    np.testing.assert_array_equal(result.points, result.path.astype(float))
    with pytest.raises(UsageError, match="path kind"):
        PlanParams(path="smooth")
