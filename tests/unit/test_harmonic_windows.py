"""The exact solver's windows (occfuse.core.planning.harmonic): orders and eliminations.

Large grids take their windows in the order of a coarse estimate of ``ln U`` and eliminate them
in nested dissection order; both are forced here on small grids (by lowering the thresholds)
and must give the same field as windows in step-distance order with minimum degree.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from occfuse.core.planning import harmonic
from occfuse.core.planning.harmonic import solve_exact
from occfuse.core.planning.obstacles import components, prepare
from occfuse.core.planning.ordering import nested_dissection
from occfuse.core.planning.planner import PlanParams

SOFT = PlanParams(robot_radius_m=0.0, safe_distance_m=3.0)  # eq. 27 over 3 cells


def rooms(n: int = 90) -> np.ndarray:
    """Rooms behind walls one cell thick (which coarse blocks see through), doors, boxes."""
    rng = np.random.default_rng(3)
    occ = np.zeros((n, n), np.float32)
    occ[0], occ[-1], occ[:, 0], occ[:, -1] = 1, 1, 1, 1
    for k in range(15, n - 5, 15):
        occ[k, :] = 1
        occ[:, k] = 1
    for k in range(15, n - 5, 15):
        for d in range(0, n - 10, 15):
            occ[k, d + 5 : d + 9] = 0
            occ[d + 8 : d + 11, k] = 0
    for _ in range(12):
        r, c = rng.integers(2, n - 6, size=2)
        occ[r : r + 3, c : c + 3] = 1
    return occ


def _field(occ: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    grid = prepare(occ, 1.0, SOFT)
    return solve_exact(grid.free, grid.factor, goal).log_u


def _reference(occ: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """U by one sparse solve of the whole component (float64: trusted above 1e-300)."""
    grid = prepare(occ, 1.0, SOFT)
    inside = components(grid.free) == components(grid.free)[goal]
    inside[goal] = False
    idx = -np.ones(occ.shape, np.int64)
    cells = np.argwhere(inside)
    idx[inside] = np.arange(len(cells))
    n = len(cells)
    rows, cols, vals = [np.arange(n)], [np.arange(n)], [4.0 / grid.factor[inside]]
    rhs = np.zeros(n)
    for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        nb = cells + np.array([dr, dc])
        j = idx[nb[:, 0], nb[:, 1]]
        keep = j >= 0
        rows.append(np.flatnonzero(keep))
        cols.append(j[keep])
        vals.append(-np.ones(int(keep.sum())))
        rhs[(nb[:, 0] == goal[0]) & (nb[:, 1] == goal[1])] += 1.0
    a = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))))
    u = np.zeros(occ.shape)
    u[inside] = spsolve(a.tocsc(), rhs)
    u[goal] = 1.0
    return u


def _assert_same(a: np.ndarray, b: np.ndarray) -> None:
    assert np.array_equal(np.isneginf(a), np.isneginf(b))
    fin = np.isfinite(a)
    np.testing.assert_allclose(a[fin], b[fin], rtol=0, atol=1e-11)  # 1e-11 relative in U


def test_nested_dissection_solves_a_window_as_minimum_degree_does() -> None:
    grid = prepare(rooms(), 1.0, SOFT)
    goal = (7, 7)
    lat = harmonic._Lattice(grid.free, grid.factor)
    st = harmonic._start(lat, goal)
    cells = np.flatnonzero(st.inside & ~st.accepted)
    matrix, rhs, _ = harmonic._assemble(st, cells[: len(cells) // 2])  # an edge: two columns
    assert (rhs[:, 1] > 0).any()
    window = cells[: len(cells) // 2]
    by_nd = harmonic._solve(matrix, rhs, nested_dissection(*np.divmod(window, lat.stride)))
    by_mmd = harmonic._solve(matrix, rhs, None)
    assert by_nd.shape == rhs.shape
    pos = by_mmd > 0
    assert pos[:, 0].sum() > 1000 and pos[:, 1].sum() > 1000
    rel = np.abs(by_nd[pos] - by_mmd[pos]) / by_mmd[pos]
    assert rel.max() < 1e-12
    assert np.abs(by_nd[~pos]).max(initial=0.0) < 1e-300
    one = harmonic._solve(matrix, rhs[:, :1], nested_dissection(*np.divmod(window, lat.stride)))
    assert (np.abs(one[:, 0] - by_nd[:, 0]) <= 1e-14 * by_nd[:, 0]).all()


@pytest.mark.parametrize("goal", [(7, 7), (46, 52)])
def test_windows_by_estimate_give_the_exact_field(
    monkeypatch: pytest.MonkeyPatch, goal: tuple[int, int]
) -> None:
    occ = rooms()
    by_distance = _field(occ, goal)
    calls: list[bool] = []
    window = harmonic._window

    def counted(st: harmonic._State, cells: np.ndarray, dissect: bool = False) -> np.ndarray:
        calls.append(dissect)
        return window(st, cells, dissect)

    monkeypatch.setattr(harmonic, "_window", counted)
    monkeypatch.setattr(harmonic, "_ESTIMATE_FROM", 40)  # the grid is ordered by an estimate
    monkeypatch.setattr(harmonic, "_COARSE_SIDE", 12)  # of 8 x 8 blocks (through the walls)
    monkeypatch.setattr(harmonic, "_BIG_CELLS", 700)  # in several windows
    by_estimate = _field(occ, goal)
    assert sum(calls) >= 3  # windows by the estimate, in nested dissection order
    _assert_same(by_estimate, by_distance)
    u = _reference(occ, goal)
    trusted = u > 1e-300
    with np.errstate(divide="ignore"):
        assert np.abs(np.log(u[trusted]) - by_estimate[trusted]).max() < 1e-9


def small_windows(monkeypatch: pytest.MonkeyPatch, by_estimate: bool) -> None:
    """Windows of about 700 cells on a small grid: by a coarse estimate of 8 x 8 blocks (in
    nested dissection order), or by the step distance from the goal."""
    if by_estimate:
        monkeypatch.setattr(harmonic, "_ESTIMATE_FROM", 40)
        monkeypatch.setattr(harmonic, "_COARSE_SIDE", 12)
        monkeypatch.setattr(harmonic, "_BIG_CELLS", 700)
    else:
        monkeypatch.setattr(harmonic, "_NEW_CELLS", 700)


@pytest.mark.parametrize("by_estimate", [False, True])
def test_exact_reports_the_share_of_cells_settled(
    monkeypatch: pytest.MonkeyPatch, by_estimate: bool
) -> None:
    grid = prepare(rooms(), 1.0, SOFT)
    small_windows(monkeypatch, by_estimate)
    fractions: list[float] = []
    shares: list[float] = []  # the share of the goal's component accepted after each window
    window = harmonic._window

    def watched(st: harmonic._State, cells: np.ndarray, dissect: bool = False) -> np.ndarray:
        ok = window(st, cells, dissect)
        if st.progress == fractions.append:  # not the coarse estimate's own solve
            shares.append(float(st.accepted[st.inside].mean()))
        return ok

    monkeypatch.setattr(harmonic, "_window", watched)
    solve_exact(grid.free, grid.factor, (7, 7), progress=fractions.append)
    assert len(shares) >= 3  # several windows
    assert fractions[:-1] == pytest.approx(shares, abs=1e-12)  # one report per window ...
    assert fractions[-1] == 1.0  # ... and the end
    assert shares[0] < 0.5 and shares[-1] == 1.0
    assert fractions == sorted(fractions)


def test_coarse_blocks_keep_connections_and_conduct_by_their_free_share() -> None:
    """``coarsen``: a block is free if any cell is (no connection lost); its factor is the
    largest of its cells', or with ``mean`` their mean (blocked cells 0)."""
    free = np.ones((4, 6), bool)
    free[:, 2] = False  # a wall through the middle blocks' left column
    free[:2, 3] = False
    free[2:, :2] = False  # the first block of the lower row: all blocked
    factor = np.full(free.shape, 0.8)
    factor[0, 0] = 1.0
    cfree, cmax = harmonic.coarsen(free, factor, 2)
    _, cmean = harmonic.coarsen(free, factor, 2, mean=True)
    assert cfree.tolist() == [[True, False, True], [False, True, True]]
    np.testing.assert_allclose(cmax, [[1.0, 0.0, 0.8], [0.0, 0.8, 0.8]])
    np.testing.assert_allclose(cmean, [[(1.0 + 3 * 0.8) / 4, 0.0, 0.8], [0.0, 0.4, 0.8]])


@pytest.mark.parametrize("by_estimate", [False, True])
@pytest.mark.parametrize("start", [(10, 12), (40, 25), (80, 85)])
def test_a_solve_until_the_start_gives_the_same_path_for_less(
    monkeypatch: pytest.MonkeyPatch, by_estimate: bool, start: tuple[int, int]
) -> None:
    """``partial``: stopped once every cell left is bounded below U(start), the ascent from
    the start takes the whole field's path cell for cell; what was solved is the same bits."""
    from occfuse.core.planning.ascent import ascend

    small_windows(monkeypatch, by_estimate)
    grid = prepare(rooms(), 1.0, SOFT)
    goal = (7, 7)
    full = solve_exact(grid.free, grid.factor, goal, start)
    part = solve_exact(grid.free, grid.factor, goal, start, partial=True)
    path_full, _ = ascend(full.log_u, grid.free, start, goal)
    path_part, _ = ascend(part.log_u, grid.free, start, goal)
    np.testing.assert_array_equal(path_part, path_full)
    solved = np.isfinite(part.log_u)
    np.testing.assert_array_equal(part.log_u[solved], full.log_u[solved])
    below = full.log_u < full.log_u[start]
    assert solved[~below & np.isfinite(full.log_u)].all()  # all above U(start) are there
    if start == (10, 12):  # near the goal: a fraction of the windows
        assert part.iterations < full.iterations and (~solved & np.isfinite(full.log_u)).any()
    if start == (80, 85):  # the far corner: every window is needed
        assert part.iterations >= full.iterations - 1
