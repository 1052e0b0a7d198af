"""The sonar's inverse model: a wide cone with angular and radial fall-off (Elfes, 1987).

A transducer at sensor pose (x, y, θ) with beam width ω reads a range R with uncertainty ε
(``max(range_noise_abs, range_noise_rel·R)``). For a cell at distance δ and bearing φ off the
axis (A. Elfes, "Sonar-based real-world mapping and navigation", IEEE J. Robotics and
Automation 3(3), 1987, after Moravec and Elfes, ICRA 1985):

    E_a(φ) = 1 - (2φ/ω)^2                                 for |φ| <= ω/2
    empty:     E_r(δ) = 1 - ((δ - R_min) / (R - ε - R_min))^2   for R_min <= δ < R - ε
    occupied:  O_r(δ) = 1 - ((δ - R) / ε)^2                     for R - ε <= δ <= R + ε

and the log-odds evidence is ``l_free·E_r·E_a`` (negative) in the empty region and
``l_occ·O_r·E_a`` on the occupied band, with ``l = log(p/(1-p))`` of the model's ``p_free`` and
``p_occ``. Cells beyond ``R + ε`` and nearer than ``R_min`` are not touched. A reading at or
beyond the maximum range (a specular dropout more often than open space) follows an explicit
policy: ``ignore`` it (default) or ``clear`` the cone to ``clear_range`` without marking
anything. Readings below ``R_min``, NaN or negative, and readings with a field of view outside
(0, π) or a non-finite pose, are skipped and counted.

With ``surface_aware`` (default) a reading's free evidence respects the surfaces a precise
sensor has put into the same grid (one grid of sonar and laser or camera). A sonar misses
surfaces: a smooth wall seen obliquely reflects the pulse away, and the echo then comes from
farther (multipath) or not at all, so the free cone of such a reading crosses the wall. Its free
evidence on a cell fades with the occupancy the grid already holds there, ``min(1, 2·(1 − P))``:
none against a surface the laser has mapped, full on unknown and free cells. In a grid of the
sonar alone the test is off: the sonar's own arcs are what its free cones must correct.

All readings of one call (a ring: the readings of one stamp) are one update, as one laser scan
is: each reading's evidence is computed on the map as it was before the ring (so
``surface_aware`` reads the map before the ring, not the ring's earlier readings), the evidence
of all readings is added cell by cell and the map is clamped once. Where no two cones of a ring
share a cell this is exactly the reading-by-reading update; where they do, it differs only
when a reading-by-reading sum would have been clamped, or a reading would have faded its free
evidence by its neighbour's arc, in between. The cones' cells and evidence of a ring are
computed in array operations over all its readings, with no Python loop per reading.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from occfuse.core.grid import GridSpec
from occfuse.core.mapping import LogOddsMap, logit
from occfuse.core.sensors.laser import ABSURD_RANGE_M, ReadingStats


@dataclass(frozen=True)
class SonarModel:
    """Parameters of the sonar model; beam width and range limits in physical units."""

    beam_width_deg: float | None = None  # None: the reading's own field_of_view
    range_noise_abs: float = 0.05  # m
    range_noise_rel: float = 0.02  # fraction of the range
    p_occ: float = 0.7
    p_free: float = 0.45  # weak: a wide cone says little about any one cell being empty
    max_range_policy: Literal["ignore", "clear"] = "ignore"
    clear_range: float = 3.0  # m, with max_range_policy "clear"
    max_range_margin: float = 0.05  # m: readings within this of max_range count as max range
    weight: float = 1.0
    surface_aware: bool = True  # in a grid with a precise sensor: no free evidence against its
    # surfaces (a smooth wall seen obliquely is one the sonar cannot hear)

    def __post_init__(self) -> None:
        if not 0.5 < self.p_occ < 1.0 or not 0.0 < self.p_free < 0.5:
            raise ValueError("sonar needs 0.5 < p_occ < 1 and 0 < p_free < 0.5")
        if self.beam_width_deg is not None and not 0 < self.beam_width_deg < 180:
            raise ValueError("sonar beam_width_deg must lie in (0, 180)")
        if self.range_noise_abs <= 0 or self.range_noise_rel < 0 or self.weight <= 0:
            raise ValueError("sonar range noise must be > 0 and weight > 0")


def classify_ranges(
    r: np.ndarray, min_range: np.ndarray, max_range: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """Masks of usable echoes and of max-range readings; the rest is invalid."""
    with np.errstate(invalid="ignore"):
        maxr = (r == np.inf) | (
            np.isfinite(r) & (r > 0) & (max_range > 0) & (r >= max_range - margin)
        )
        echo = (
            np.isfinite(r)
            & np.isfinite(min_range)
            & (r >= min_range)
            & (r > 0)
            & (r <= ABSURD_RANGE_M)
            & ~maxr
        )
        # a corrupt (NaN) min_range or max_range: the reading is invalid, as for the laser;
        # a max_range that is not positive (unset) bounds nothing
        sound = np.isfinite(min_range) & ~np.isnan(max_range)
        maxr &= sound
        echo &= sound
    return echo, maxr


def sane_geometry(poses: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Readings whose cone can be drawn: beam width in (0, π) and a finite pose (k, 3).

    A corrupt field of view or pose makes a reading invalid, whatever its range.
    """
    w = np.asarray(width, np.float64)
    return (
        np.isfinite(w)
        & (w > 0)
        & (w < math.pi)
        & np.isfinite(np.asarray(poses, np.float64).reshape(-1, 3)).all(axis=1)
    )


def integrate_readings(
    grid: LogOddsMap,
    poses: np.ndarray,
    ranges: np.ndarray,
    fov: np.ndarray,
    min_range: np.ndarray,
    max_range: np.ndarray,
    model: SonarModel,
    mark: np.ndarray | None = None,
    surfaces: bool = False,
) -> ReadingStats:
    """Update ``grid`` with sonar readings, all of them at once.

    ``poses`` (k, 3) sensor poses (x, y, θ) in the world; ``ranges``, ``fov`` (rad),
    ``min_range``, ``max_range`` (k,). ``mark`` (k,) bool: False integrates a reading's free
    cone only (used by the sonar filter for readings that the laser already maps).
    ``surfaces``: ``grid`` holds a precise sensor's surfaces too, which the free cones respect
    when ``model.surface_aware`` (see the module's docstring).

    The readings of one call (a ring: one stamp) are one update, as a laser scan is: every
    reading's evidence is computed on the map as it was before the call (which is what
    ``surfaces`` reads), the evidence of all readings is summed cell by cell (in float32, in
    the readings' order) and the sum is clamped once. Where no two cones share a cell this is
    exactly the reading-by-reading update.
    """
    r = np.asarray(ranges, np.float64).reshape(-1)
    top = np.asarray(max_range, np.float64).reshape(-1)
    r_min = np.asarray(min_range, np.float64).reshape(-1)
    echo, maxr = classify_ranges(r, r_min, top, model.max_range_margin)
    width = (
        np.full(r.shape, math.radians(model.beam_width_deg))
        if model.beam_width_deg is not None
        else np.asarray(fov, np.float64).reshape(-1)
    )
    poses = np.asarray(poses, np.float64).reshape(-1, 3)
    sane = sane_geometry(poses, width)
    echo &= sane
    maxr &= sane
    stats = ReadingStats(int(echo.sum()), int(maxr.sum()), int((~echo & ~maxr).sum()))
    clear = maxr if model.max_range_policy == "clear" else np.zeros_like(maxr)
    draw = np.flatnonzero(echo | clear)
    if draw.size == 0:
        return stats
    marked = np.ones(r.shape, bool) if mark is None else np.asarray(mark, bool).reshape(-1)
    lf, lo = logit(model.p_free) * model.weight, logit(model.p_occ) * model.weight
    is_echo = echo[draw]
    top_d = top[draw]
    with np.errstate(invalid="ignore"):
        cleared = np.where(top_d > 0, np.minimum(model.clear_range, top_d), model.clear_range)
    rk = np.where(is_echo, r[draw], cleared)
    rel = model.range_noise_rel * rk
    eps = np.where(rel > model.range_noise_abs, rel, model.range_noise_abs)  # (as max(a, b))
    l_occ = np.where(is_echo & marked[draw], lo, 0.0)
    cells = cone_cells(grid.spec, poses[draw], rk + eps, width[draw], r_min[draw])
    if cells.flat.size == 0:
        return stats
    if grid.logodds.shape != grid.spec.shape:
        raise RuntimeError("LogOddsMap: the map was spent by to_grid")
    val = _evidence(
        grid, cells, rk, eps, width[draw], r_min[draw], lf, l_occ, surfaces and model.surface_aware
    )
    _add_clamped(grid, cells.flat, val)
    return stats


@dataclass(frozen=True, eq=False)
class Cones:
    """The cells of many readings' cones, reading after reading.

    ``owner`` (n,): the reading (its index in the call) a cell belongs to, non-decreasing;
    ``flat`` (n,): the cell's flat index in the grid (``row * cols + col``), each at most once
    per reading, in row-major order within a reading; ``d``: the distance (m) of the cell's
    centre from the reading's apex; ``phi``: its bearing off the axis (rad), or None when not
    asked for.
    """

    owner: np.ndarray
    flat: np.ndarray
    d: np.ndarray
    phi: np.ndarray | None


CHUNK_CELLS = 1 << 16  # cells tested at once: their arrays stay in the cache, memory bounded


def cone_cells(
    spec: GridSpec,
    poses: np.ndarray,
    reach: np.ndarray,
    width: np.ndarray,
    r_min: np.ndarray,
    bearing: bool = True,
    above: tuple[np.ndarray, float] | None = None,
    window_reach: np.ndarray | None = None,
) -> Cones:
    """The cells of ``spec`` inside each reading's cone of ``width`` (rad) out to ``reach``.

    ``poses`` (k, 3); ``reach``, ``width``, ``r_min`` (k,). A cell is inside when its centre is
    within half the width of the axis, no farther than ``reach`` and no nearer than ``r_min``.
    Readings with a non-finite pose, a width outside (0, π) or a reach outside
    (0, 2·ABSURD_RANGE_M] have no cells (no cone to draw: a max-range reading of a sensor whose
    max_range is inf...). Each reading's cells are searched in a window around its cone (the
    apex and seven points along the arc, padded by a cell, clipped to the grid), and on each
    row of the window only along the cone's chord (widened by a cell or two); the rows of all
    readings are laid out as one array of cells, by blocks of about ``CHUNK_CELLS``.

    ``above`` (values, threshold): only the cells whose ``values`` (an array of the grid's
    shape) exceed ``threshold``, tested first (a cheap look-up that spares the geometry of the
    other cells). ``window_reach`` (k,): the reach that sizes the windows, when it is not
    ``reach`` (the cells of a cone are then those of the wider cone's window).
    """
    poses = np.asarray(poses, np.float64).reshape(-1, 3)
    reach = np.asarray(reach, np.float64).reshape(-1)
    wreach = reach if window_reach is None else np.asarray(window_reach, np.float64).reshape(-1)
    width = np.asarray(width, np.float64).reshape(-1)
    r_min = np.asarray(r_min, np.float64).reshape(-1)
    rows, cols = spec.shape
    res, (ox, oy) = spec.resolution_m, spec.origin_m
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        ok = np.isfinite(poses).all(axis=1) & (width > 0) & (width < math.pi)
        ok &= (reach > 0) & (reach <= 2 * ABSURD_RANGE_M)
        ok &= (wreach >= reach) & (wreach <= 2 * ABSURD_RANGE_M)
        keep = np.flatnonzero(ok)
        px, py, yaw = poses[keep].T
        reach, width, r_min, wreach = reach[keep], width[keep], r_min[keep], wreach[keep]
        half = width / 2.0
        ang = np.empty((keep.size, 9))
        ang[:, :7] = (yaw - half)[:, None] + np.arange(7) * (width / 6.0)[:, None]
        ang[:, 7], ang[:, 8] = yaw, half
        cos, sin = np.cos(ang), np.sin(ang)
        xs = px[:, None] + wreach[:, None] * cos[:, :7]
        ys = py[:, None] + wreach[:, None] * sin[:, :7]
        ends = np.stack(
            [
                np.minimum(xs.min(axis=1), px),
                np.minimum(ys.min(axis=1), py),
                np.maximum(xs.max(axis=1), px),
                np.maximum(ys.max(axis=1), py),
            ]
        )
        # the window, clipped to the grid in floats (a far pose must not overflow an int)
        win = np.floor((ends - np.array([[ox], [oy], [ox], [oy]])) / res) + _PAD
        win = np.minimum(
            np.maximum(win, [[0], [0], [-1], [-1]]), [[cols], [rows], [cols - 1], [rows - 1]]
        )
        good = np.flatnonzero((win[2] >= win[0]) & (win[3] >= win[1]))
        if good.size == 0:
            return _no_cells(bearing)
        table = _table(spec, px, py, reach, r_min, cos, sin, win)[:, good]
    r0 = win[1, good].astype(np.intp)
    h = win[3, good].astype(np.intp) - r0 + 1
    owner = np.repeat(np.arange(h.size), h)
    row = np.arange(owner.size) + np.repeat(r0 - (np.cumsum(h) - h), h)
    per_row = table[:, owner]  # (parameters, rows): each parameter contiguous
    dy = oy + (row + 0.5) * res - per_row[_PY]
    with np.errstate(invalid="ignore", over="ignore"):  # (an apex far off the grid)
        first, n = _chord(per_row, dy, res)
    # the window columns of all readings: dx and its products with the axis, per column
    c0 = table[_C0].astype(np.intp)
    w = table[_C1].astype(np.intp) - c0 + 1
    c_owner = np.repeat(np.arange(w.size), w)
    c_start = np.cumsum(w) - w
    col = np.arange(c_owner.size) + np.repeat(c0 - c_start, w)
    x = _column_centres(ox, res, cols)
    dx = x[col] - table[_PX, c_owner]
    columns = _Columns(col, dx, dx * table[_COS, c_owner], dx * table[_SIN, c_owner], dx * dx)
    # each row's first cell's column in that table
    at = (c_start - c0)[owner] + first
    rows_of = _Rows(spec, keep[good][owner], row, at, n, dy, per_row, columns, above)
    if int(n.sum()) <= CHUNK_CELLS:
        return rows_of.cells(0, owner.size, bearing)
    block = (np.cumsum(n) - n) // CHUNK_CELLS
    cuts = np.concatenate([[0], np.flatnonzero(np.diff(block)) + 1, [owner.size]])
    parts = [rows_of.cells(int(a), int(b), bearing) for a, b in itertools.pairwise(cuts)]
    return Cones(
        np.concatenate([q.owner for q in parts]),
        np.concatenate([q.flat for q in parts]),
        np.concatenate([q.d for q in parts]),
        np.concatenate([q.phi for q in parts if q.phi is not None]) if bearing else None,
    )


_PAD = np.array([[-1.0], [-1.0], [1.0], [1.0]])  # (a cell around the window)

# the rows of the per-reading table that cone_cells gathers onto each window row
_PX, _PY, _COS, _SIN, _COS_HALF, _REACH, _R_MIN = range(7)
_CHORD = 7  # (reach + half a cell)², the disc the chord is cut from
_LO, _HI = 8, 12  # the edges' lower and upper bounds on dx: rows α1, β1, α2, β2 (α + β·dy)
_XI, _C0, _C1 = 16, 17, 18  # (px - ox) / res; the window's first and last column


def _table(
    spec: GridSpec,
    px: np.ndarray,
    py: np.ndarray,
    reach: np.ndarray,
    r_min: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
    win: np.ndarray,
) -> np.ndarray:
    """The per-reading parameters (19, k) that the window rows and their cells need.

    The cone's edge at yaw - ω/2 (unit vector e1) bounds it by ``cross(e1, v) >= 0``, the one
    at yaw + ω/2 (e2) by ``cross(v, e2) >= 0``: ``a·dx + b·dy >= 0``, widened to ``>= -m``
    (half a cell). Where ``a > 0`` that is ``dx >= α + β·dy`` with ``α = -m/a``, ``β = -b/a``;
    where ``a < 0`` an upper bound; an edge with ``|a|`` tiny bounds nothing (the chord is then
    only wider). Unused bounds are ``α = ∓inf``, ``β = 0``.
    """
    m = 0.5 * spec.resolution_m
    t = np.empty((19, px.size))
    t[_PX], t[_PY], t[_COS], t[_SIN], t[_COS_HALF] = px, py, cos[:, 7], sin[:, 7], cos[:, 8]
    t[_REACH], t[_R_MIN] = reach, r_min
    t[_CHORD] = (reach + m) ** 2
    a = np.stack([-sin[:, 0], sin[:, 6]])
    b = np.stack([cos[:, 0], -cos[:, 6]])
    lower, upper = a > 1e-9, a < -1e-9
    safe = np.where(lower | upper, a, 1.0)
    alpha, beta = -m / safe, -b / safe
    t[_LO : _LO + 4 : 2] = np.where(lower, alpha, -np.inf)
    t[_LO + 1 : _LO + 4 : 2] = np.where(lower, beta, 0.0)
    t[_HI : _HI + 4 : 2] = np.where(upper, alpha, np.inf)
    t[_HI + 1 : _HI + 4 : 2] = np.where(upper, beta, 0.0)
    t[_XI] = (px - spec.origin_m[0]) / spec.resolution_m
    t[_C0], t[_C1] = win[0], win[2]
    return t


def _no_cells(bearing: bool) -> Cones:
    none = np.zeros(0, np.intp)
    return Cones(none, none, np.zeros(0), np.zeros(0) if bearing else None)


def _chord(per_row: np.ndarray, dy: np.ndarray, res: float) -> tuple[np.ndarray, np.ndarray]:
    """The first column and the number of columns of a cone's chord on each window row.

    ``per_row``: each row's reading (cone_cells' table, by rows), ``dy`` the row centre's
    offset from the apex. The cone is the disc of its reach cut by the half-planes of its two
    edges (the half width is below π/2); both are widened by half a cell and the columns by
    one more, so that every cell centre inside the cone as ``_Rows.cells`` tests it, whatever
    its rounding, lies on the chord; the chord is clipped to the window.
    """
    inv = 1.0 / res
    left = per_row[_CHORD] - dy * dy  # < 0: the row misses the disc
    chord = np.sqrt(np.maximum(left, 0.0))
    edge = per_row[_LO : _HI + 4 : 2] + per_row[_LO + 1 : _HI + 4 : 2] * dy  # α + β·dy, (4, rows)
    lo = np.maximum(np.maximum(edge[0], edge[1]), -chord)
    hi = np.minimum(np.minimum(edge[2], edge[3]), chord)
    xi = per_row[_XI]
    first = np.ceil((lo * inv + xi) - 1.5)  # (a cell beyond the chord's first centre)
    last = np.floor((hi * inv + xi) + 0.5)
    c0, c1 = per_row[_C0], per_row[_C1]
    first = np.minimum(np.maximum(first, c0), c1 + 1)
    n = np.maximum(np.minimum(last, c1) - first + 1, 0)
    n[left < 0] = 0
    return first.astype(np.intp), n.astype(np.intp)


@functools.lru_cache(maxsize=8)
def _column_centres(ox: float, res: float, cols: int) -> np.ndarray:
    """The x of each grid column's centre, ``ox + (c + 0.5)·res`` (read-only)."""
    x = ox + (np.arange(cols) + 0.5) * res
    x.flags.writeable = False
    return x


@dataclass(frozen=True, eq=False)
class _Columns:
    """The window columns of cone_cells' readings: the grid column ``col`` and, for the
    column's reading, ``dx = ox + (col + 0.5)·res - px``, ``dx·cos θ``, ``dx·sin θ``, ``dx²``.
    """

    col: np.ndarray
    dx: np.ndarray
    dx_cos: np.ndarray
    dx_sin: np.ndarray
    dx2: np.ndarray


@dataclass(frozen=True, eq=False)
class _Rows:
    """The window rows of cone_cells: ``n`` cells to test on each, from ``at`` in ``columns``.

    ``reading``: the reading (index in the call) of each row; ``dy``: the row centre's offset
    from the apex; ``per_row``: its reading's column of cone_cells' table.
    """

    spec: GridSpec
    reading: np.ndarray
    row: np.ndarray
    at: np.ndarray
    n: np.ndarray
    dy: np.ndarray
    per_row: np.ndarray
    columns: _Columns
    above: tuple[np.ndarray, float] | None = None  # (values, threshold): only cells above

    def cells(self, a: int, b: int, bearing: bool) -> Cones:
        """The cone cells on rows ``a`` to ``b`` (exclusive).

        A window is separable: the arithmetic is that of one reading's window broadcast over
        its rows and columns, value for value: ``along = dx·cos θ + dy·sin θ``,
        ``across = dy·cos θ - dx·sin θ``, ``d = sqrt(dx² + dy²)``; a cell is inside when
        ``along > d·cos(ω/2)`` and ``r_min <= d <= reach``.
        """
        n = self.n[a:b]
        rows = self.per_row[:, a:b]
        dy = self.dy[a:b]
        cs = self.columns

        start = np.cumsum(n) - n
        ri = np.repeat(np.arange(n.size), n)  # the row (from a) of each cell
        t = np.arange(ri.size) + np.repeat(self.at[a:b] - start, n)
        base = self.row[a:b] * self.spec.shape[1]

        def each(v: np.ndarray) -> np.ndarray:  # a value per row, on each cell of the row
            return np.repeat(v, n)

        if self.above is not None:  # only the cells above the threshold: look them up first
            values, threshold = self.above
            pick = np.flatnonzero(values.reshape(-1)[each(base) + cs.col[t]] > threshold)
            ri, t = ri[pick], t[pick]

            def each(v: np.ndarray) -> np.ndarray:  # (the same, on the cells picked)
                return v[ri]

        along = cs.dx_cos[t] + each(dy * rows[_SIN])
        d = np.sqrt(cs.dx2[t] + each(dy * dy))  # (the distance needs no rotation)
        inside = along > d * each(rows[_COS_HALF])
        inside &= d <= each(rows[_REACH])
        inside &= d >= each(rows[_R_MIN])
        k = np.flatnonzero(inside)
        rk = ri[k]
        tk = t[k]
        d_k = d[k]
        phi = None
        if bearing:  # (along > 0 inside: atan2(across, along) is asin(across / d))
            across = (dy * rows[_COS])[rk] - cs.dx_sin[tk]
            phi = np.arcsin(across / d_k)
        return Cones(self.reading[a:b][rk], base[rk] + cs.col[tk], d_k, phi)


def _evidence(
    grid: LogOddsMap,
    cells: Cones,
    r: np.ndarray,
    eps: np.ndarray,
    width: np.ndarray,
    r_min: np.ndarray,
    lf: float,
    lo: np.ndarray,
    surfaces: bool,
) -> np.ndarray:
    """Elfes' evidence of each cone cell (float32), from its reading's parameters (k,).

    ``cells.owner`` indexes ``r``, ``eps``, ``width``, ``r_min`` and ``lo`` (0: free cone only).
    Both terms are ``coef · max(1 - ((δ - a) / s)², 0)``: ``l_free`` with ``a = R_min``,
    ``s = R - ε - R_min`` on the empty region (where the max is idle: ``δ < R - ε``), ``l_occ``
    with ``a = R``, ``s = ε`` on the band; so each cell takes its three numbers from a table
    of two rows per reading.
    """
    o, di = cells.owner, cells.d
    assert cells.phi is not None
    counts = np.bincount(o, minlength=r.size)
    empty_end = r - eps
    band = di >= np.repeat(empty_end, counts)  # not empty: on the band (or beyond, never)
    # (a reading whose R - eps is not beyond R_min has no empty cell: its free term is unused)
    span = np.where(empty_end > r_min, empty_end - r_min, 1.0)
    table = np.empty((3, r.size, 2))
    table[0, :, 0], table[0, :, 1] = r_min, r
    table[1, :, 0], table[1, :, 1] = span, eps
    table[2, :, 0], table[2, :, 1] = lf, lo
    pick = 2 * o + band
    a, s, coef = table.reshape(3, -1)[:, pick]
    u = (di - a) / s
    val = 1.0 - u * u
    np.maximum(val, 0.0, out=val)  # (never above 1)
    val *= coef
    if surfaces:  # a sonar misses surfaces (specular, multipath): see free_share
        val *= np.where(band, 1.0, free_share(grid, cells.flat))
    q = cells.phi / np.repeat(width / 2.0, counts)
    val *= 1.0 - q * q
    return val.astype(np.float32)


def _add_clamped(grid: LogOddsMap, flat: np.ndarray, val: np.ndarray) -> None:
    """Add ``val`` (float32) to the cells ``flat`` of ``grid`` (repeats sum up), then clamp."""
    cells = grid.logodds.reshape(-1)
    np.add.at(cells, flat, val)
    lo, hi = np.float32(logit(grid.clamp_min)), np.float32(logit(grid.clamp_max))
    cells[flat] = np.clip(cells[flat], lo, hi)


def free_share(grid: LogOddsMap, flat: np.ndarray) -> np.ndarray:
    """The share ``min(1, 2·(1 - P))`` of a free cone's evidence on the cells ``flat``.

    ``P`` is the occupancy probability the map holds (0.5 unknown). A sonar hears a smooth
    surface only near normal incidence: seen obliquely, the wall beside a door reflects the
    pulse away, and the echo comes from farther (multipath) or not at all. So a reading whose
    free cone crosses a surface that the map already holds (the laser's wall in one grid) says
    nothing against that surface: its free evidence there fades with the map's occupancy (full
    on unknown and free cells, none on certain surfaces). The share is 1 exactly wherever
    ``P <= 0.5`` (log-odds <= 0), so ``P`` is computed only where it is higher.
    """
    lg = grid.logodds.reshape(-1)[flat]
    share = np.ones(flat.shape)
    up = np.flatnonzero(lg > 0)
    p = 1.0 / (1.0 + np.exp(-lg[up].astype(np.float64)))
    share[up] = np.minimum(1.0, 2.0 * (1.0 - p))
    return share
