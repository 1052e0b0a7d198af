"""The exact solution of eq. 25/27 as ``ln U``, solved in windows along the goal distance.

See the ``exact`` solver in :mod:`occfuse.core.planning`: sparse direct solves of windows whose
known boundary values are rescaled to 1e300, each cell accepted once a maximum-principle bound
shows the truncation changes it by less than 1e-12 relative. Windows are taken in order of the
step distance from the goal (SuperLU's minimum degree ordering), or on grids of more than
``_ESTIMATE_FROM`` cells a side in order of a coarse estimate of ``ln U`` (their far edges then
lie near a level line of U, which keeps the bound tight; such windows are two-dimensional
regions rather than bands, eliminated in nested dissection order).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse import csgraph
from scipy.sparse.linalg import splu

from occfuse.core.planning.obstacles import Cell, components
from occfuse.core.planning.ordering import nested_dissection

_LN_TOP = math.log(1e300)  # the largest boundary value of a window is scaled to this
_FLOOR = 1e-250  # window values below this are not trusted (too near underflow)
_LN_TOL = math.log(1e12)  # accepted cells: truncation error below 1e-12 relative
_TARGET = 1000.0  # nats of decay a window aims to span
_NEW_CELLS = 250_000  # cells a window takes on at most (besides those left from the last one)
_BIG_CELLS = 250_000  # the same for windows taken by the estimate
_ESTIMATE_FROM = 512  # grids more cells a side than this take their windows by an estimate ...
_COARSE_SIDE = 256  # ... of ln U on at most this many blocks a side


Progress = Callable[[float], None]
"""``progress(fraction)``: how much of a solve is done, in [0, 1], non-decreasing."""


def no_progress(fraction: float) -> None:
    """No progress display."""


@dataclass(frozen=True)
class Field:
    """What a solver returns: ``ln U`` (``-inf`` where U = 0), its iterations and warnings."""

    log_u: NDArray[np.float64]
    iterations: int
    warnings: tuple[str, ...] = ()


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
    progress: Progress = no_progress
    settled: int = 1  # accepted cells (the goal to begin with)
    total: int = 1  # cells of ``inside``
    stop_at: int | None = None  # stop once this cell is settled above every other (flat)
    unsettled: float = math.inf  # a bound on ln u of every cell not accepted (after a window)


def _determined(st: _State) -> bool:
    """Whether every cell not settled lies below ``stop_at``'s U: a strict ascent from there
    (:func:`~occfuse.core.planning.ascent.ascend`) then never looks at one, so its path is the
    one of the whole field, cell for cell."""
    s = st.stop_at
    return s is not None and bool(st.accepted[s]) and st.unsettled + 1e-9 < st.log_u[s]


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
    rows_major = sp.csr_matrix((vals, (r, c)), shape=(n, n))  # (csgraph takes CSR as it is)
    # symmetric: its CSR arrays are its CSC arrays, so SuperLU gets it without a conversion
    matrix = sp.csc_matrix((rows_major.data, rows_major.indices, rows_major.indptr), (n, n))
    br, bl = np.concatenate(b_rows), np.concatenate(b_log)
    ncomp, label = csgraph.connected_components(rows_major, directed=False)
    top = np.full(ncomp, -np.inf)
    np.maximum.at(top, label[br], bl)
    scale = np.where(np.isfinite(top), st.lat.ln_top - top, 0.0)
    rhs = np.bincount(br, weights=np.exp(bl + scale[label[br]]), minlength=n)
    return matrix, np.c_[rhs, outer], scale[label]


def _solve(
    matrix: sp.csc_matrix, rhs: NDArray[np.float64], perm: NDArray[np.int64] | None
) -> NDArray[np.float64]:
    """``matrix^-1 rhs`` by SuperLU without pivoting (the matrix is a symmetric M-matrix).

    The elimination order is ``perm`` (cells), or SuperLU's minimum degree one when it is None.
    """
    if perm is None:
        return _superlu(matrix, rhs, "MMD_AT_PLUS_A")
    out = np.empty_like(rhs)
    out[perm] = _superlu(matrix[perm][:, perm].tocsc(), rhs[perm], "NATURAL")
    return out


def _superlu(matrix: sp.csc_matrix, rhs: NDArray[np.float64], order: str) -> NDArray[np.float64]:
    """SuperLU's solve in its column order ``order`` (``NATURAL``: the matrix's own)."""
    lu = splu(matrix, permc_spec=order, diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return np.asarray(lu.solve(rhs))


def _window(st: _State, cells: NDArray[np.int64], dissect: bool = False) -> NDArray[np.bool_]:
    """Solve one window, store the cells it settles and return which those are.

    ``v`` solves the window with the cells beyond it (``outer``) at 0, so ``v <= u``; ``h`` is
    the same solve with 1 there. Let ``m`` bound ``u`` beyond the window. Since ``u`` there is at
    most its maximum on the window's edge (maximum principle), ``u <= v + m h`` gives
    ``m <= V / (1 - H)`` with ``V, H`` the maxima of ``v, h`` on the edge, and the truncation
    error of a cell is at most ``m · h``. (No accepted cell borders the cells beyond: the edge
    is never accepted, and the cells beyond a window only shrink from one window to the next.)
    With ``dissect`` the window is eliminated in :func:`nested_dissection` order (its cells are
    assembled in that order, so the matrix needs no permuting); ``ok`` is in ``cells``' order.
    """
    order = nested_dissection(*np.divmod(cells, st.lat.stride)) if dissect else None
    if order is not None:
        cells = cells[order]
    matrix, rhs, scale = _assemble(st, cells)
    edge = rhs[:, 1] > 0
    both = rhs if edge.any() else rhs[:, :1]
    sol = _solve(matrix, both, None) if order is None else _superlu(matrix, both, "NATURAL")
    v = sol[:, 0]
    log_m = -math.inf  # bounds u beyond the window (nothing is beyond it without an edge)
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
    if st.stop_at is not None:  # every cell left: u <= v + m h in the window (v below the
        left = ~ok  # floor taken as twice the floor), u <= m beyond it
        with np.errstate(divide="ignore"):
            low = np.fmax(log_v[left], math.log(2 * _FLOOR) - scale[left])  # (fmax: no NaN)
        st.unsettled = max(log_m, float(np.logaddexp(low, bound[left]).max(initial=-np.inf)))
    st.log_u[cells[ok]] = log_v[ok]
    st.accepted[cells[ok]] = True
    st.settled += int(ok.sum())
    st.progress(st.settled / st.total)
    if order is not None:
        ok_in = np.empty_like(ok)
        ok_in[order] = ok
        return ok_in
    return ok


def solve_exact(
    free: NDArray[np.bool_],
    factor: NDArray[np.float64],
    goal: Cell,
    start: Cell | None = None,
    domain: NDArray[np.bool_] | None = None,
    progress: Progress = no_progress,
    partial: bool = False,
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
        With ``partial``: stop once every cell not yet settled is bounded below
        ``U(start)`` (those cells are left at ``-inf``): the strict ascent from ``start`` takes
        the path it takes on the whole field, cell for cell, for a fraction of the work when
        the start lies near the goal. Otherwise unused.
    domain
        Optional bool mask restricting the free cells further (used by ``fast``).
    progress
        Called with the fraction of the goal's component settled, after each window.
    partial
        See ``start``.
    """
    lat = _Lattice(free if domain is None else free & domain, factor)
    st = _start(lat, goal)
    st.progress, st.total = progress, int(st.inside.sum())
    if partial and start is not None and st.inside[lat.flat(start)]:
        st.stop_at = lat.flat(start)
    g = lat.flat(goal)
    if domain is None and min(lat.shape) > _ESTIMATE_FROM:
        windows = _by_estimate(st, free, factor, goal)
    else:
        windows = _by_distance(st, g)
    progress(1.0)
    return Field(lat.unpad(st.log_u), windows)


def _start(lat: _Lattice, goal: Cell) -> _State:
    """Nothing known but the goal (ln U = 0), in the goal's component of ``lat``."""
    g = lat.flat(goal)
    labels = components(lat.free.reshape(lat.shape[0] + 2, -1)).ravel()
    inside = labels == labels[g]
    st = _State(
        lat,
        inside,
        np.full(inside.size, -np.inf),
        np.zeros(inside.size, bool),
        np.full(inside.size, -1, dtype=np.int64),
    )
    st.log_u[g], st.accepted[g] = 0.0, True
    return st


def _by_distance(st: _State, g: int) -> int:
    """Solve in windows of cells taken by their step distance from the goal; the windows."""
    cells, dist = _geodesic(st.lat, st.inside, g)
    order = np.argsort(dist, kind="stable")
    cells, dist = cells[order], dist[order]
    level_of = np.zeros(st.inside.size, dtype=np.int64)
    level_of[cells] = dist
    pending = np.empty(0, dtype=np.int64)
    start_at, top_level, span, windows = 1, 1, 32, 0
    while start_at < len(cells) or len(pending):
        stop = _band_end(dist, start_at, top_level + span, max(_NEW_CELLS, 2 * len(pending)))
        window = np.concatenate([pending, cells[start_at:stop]])
        ok = _window(st, window)
        windows += 1
        if _determined(st):
            break
        if not ok.any() and stop == len(cells) == start_at:  # pragma: no cover - a bug
            raise RuntimeError("exact solver: a window with nothing beyond it settled no cell")
        pending = window[~ok]
        top_level = int(dist[stop - 1]) + 1 if stop > start_at else top_level
        span = _next_span(span, level_of[window], st.log_u[window], ok, top_level)
        start_at = stop
    return windows


def _by_estimate(
    st: _State, free: NDArray[np.bool_], factor: NDArray[np.float64], goal: Cell
) -> int:
    """Solve in windows of cells taken by a coarse estimate of ``ln U``; the windows.

    The estimate is ``exact`` on blocks of ``k x k`` cells (free if any of its cells is, with
    their largest ``1 - M'``), so that a window's far edge follows a level line of ``U`` rather
    than of the step distance; the order only decides which cells a window takes, not the
    values it accepts (each is still bounded as in :func:`_window`).
    """
    k = math.ceil(max(free.shape) / _COARSE_SIDE)
    cfree, cfactor = coarsen(free, factor, k)
    coarse = solve_exact(cfree, cfactor, (goal[0] // k, goal[1] // k))
    rows, cols = free.shape
    est = np.repeat(np.repeat(coarse.log_u, k, axis=0), k, axis=1)[:rows, :cols]
    drop = -np.pad(est, 1, constant_values=-np.inf).ravel()  # estimated -ln U
    cells = np.flatnonzero(st.inside & ~st.accepted)
    order = np.argsort(drop[cells], kind="stable")
    cells = cells[order]
    key = drop[cells]
    pending = np.empty(0, dtype=np.int64)
    at, span, windows = 0, _TARGET / 2, coarse.iterations
    while at < len(cells) or len(pending):
        stop = at
        if at < len(cells):
            stop = int(np.searchsorted(key, key[at] + span, side="right"))
            stop = max(min(stop, at + max(_BIG_CELLS, 2 * len(pending))), at + 1)
        window = np.concatenate([pending, cells[at:stop]])
        ok = _window(st, window, dissect=True)
        windows += 1
        if _determined(st):
            break
        if not ok.any() and stop == len(cells) == at:  # pragma: no cover - a bug
            raise RuntimeError("exact solver: a window with nothing beyond it settled no cell")
        pending = window[~ok]
        span = _next_drop(span, drop[window], st.log_u[window], ok)
        at = stop
    return windows


def _next_drop(
    span: float, drop: NDArray[np.float64], log_u: NDArray[np.float64], ok: NDArray[np.bool_]
) -> float:
    """Estimated decay the next window should add so that it spans about ``_TARGET`` nats."""
    if not ok.any():
        return 2 * span
    d, lu = drop[ok], log_u[ok]
    extent = float(d.max() - d.min())
    fall = float(lu.max() - lu.min())
    if extent <= 0 or fall <= 0:
        return 2 * span
    return float(np.clip(_TARGET * extent / fall, span / 4, 4 * span))


def coarsen(
    free: NDArray[np.bool_], factor: NDArray[np.float64], k: int, mean: bool = False
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Blocks of ``k x k`` cells: free if any cell is, with the largest factor of their cells.

    With ``mean`` a free block's factor is the mean over its cells instead (blocked cells count
    0): a block a wall half fills, or with a narrow gap, then conducts less than open floor.
    """
    rows, cols = free.shape
    shape = (-(-rows // k), k, -(-cols // k), k)
    fa = np.where(free, factor, 0.0)
    if (rows, cols) != (shape[0] * k, shape[2] * k):  # pad to whole blocks
        pad = ((0, shape[0] * k - rows), (0, shape[2] * k - cols))
        free, fa = np.pad(free, pad), np.pad(fa, pad)
    cfree = np.asarray(free.reshape(shape).any(axis=(1, 3)))
    blocks = fa.reshape(shape)
    return cfree, blocks.mean(axis=(1, 3)) if mean else blocks.max(axis=(1, 3))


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
