"""A geometric nested-dissection ordering of grid cells, for sparse direct solves.

On a 4-neighbour grid graph, the cells on one row (or column) separate those above it from
those below it. :func:`nested_dissection` bisects the cells recursively by such lines and numbers
each separator after both halves, which keeps the sparse factor of a grid Laplacian on a
two-dimensional region small (fill ``O(n log n)``, work ``O(n^1.5)``). Of the lines that leave at
least ``BALANCE`` of a part's cells on either side, it takes the one with the fewest cells, so
that on a map the cuts run along walls and through doors rather than across open floor (on the
windows of a 2048^2 office map, a third less fill in the factor than cutting at the median).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

LEAF = 8  # parts of at most this many cells are not cut further
BALANCE = 0.3  # a cut leaves at least this share of a part's cells on each side, where it can

_NONE = np.iinfo(np.int64).max
_WEIGHT = np.int64(1) << 40  # a line's score: its cells first, then its imbalance


def nested_dissection(
    rows: NDArray[np.int64], cols: NDArray[np.int64], leaf: int = LEAF
) -> NDArray[np.int64]:
    """The elimination order of the cells at (``rows``, ``cols``): ``perm[k]`` is the k-th.

    Each part of more than ``leaf`` cells is cut by the grid row or column with the fewest of
    its cells among those that leave at least ``BALANCE`` of them on each side (ties: the more
    balanced line, then rows when the part is at least as tall as wide); a part with no such
    line (too small, or all its cells on few lines) is cut at the median of its longer side.
    The cells before the line take the first positions of the part, those after it the next
    ones and the cells on the line (which separate the two, for 4-neighbour adjacency) the last
    ones; the halves keep their cells' order. All parts of one level are cut at once (no
    per-cell loops).

    Parameters
    ----------
    rows, cols
        (n,) coordinates of distinct cells.
    leaf
        Largest part that is not cut (>= 1).

    Returns
    -------
    (n,) int64 permutation of ``range(n)``.
    """
    n = len(rows)
    pos = np.empty(n, dtype=np.int64)  # the final position of each cell
    idx = np.arange(n, dtype=np.int64)  # the cells still to place, grouped by part
    r, c = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    lo = np.zeros(1 if n else 0, dtype=np.int64)  # the first position of each part
    pid = np.zeros(n, dtype=np.int64)  # the part of each cell (non-decreasing)
    while len(idx):
        starts = np.flatnonzero(np.r_[True, pid[1:] != pid[:-1]])
        count = np.diff(np.r_[starts, len(idx)])
        nparts = len(starts)
        rline, rsize, rspan = _best_line(r, pid, starts, count)
        cline, csize, cspan = _best_line(c, pid, starts, count)
        by_row = (rsize < csize) | ((rsize == csize) & (rspan >= cspan))
        line = np.where(by_row, rline, cline)
        none = (rsize == _NONE) & (csize == _NONE)
        if none.any():  # the median of the longer side
            by_row = np.where(none, rspan >= cspan, by_row)
            co = np.where(by_row[pid], r, c)
            order = np.argsort(pid * (int(co.max()) - int(co.min()) + 1) + co, kind="stable")
            line = np.where(none, co[order][starts + count // 2], line)
        coord = np.where(by_row[pid], r, c)
        cut = count > leaf
        side = np.sign(coord - line[pid])  # -1 before the line, 0 on it, 1 after it
        side[~cut[pid]] = -2  # the cells of parts not cut keep their order
        kept = np.flatnonzero(side == -2)
        pos[idx[kept]] = (lo - starts)[pid[kept]] + kept  # the part's first position + rank
        on = side == 0
        n_on = np.bincount(pid[on], minlength=nparts)
        pos[idx[on]] = (lo + count - n_on)[pid[on]] + _rank_in_part(on, n_on, count)[on]
        before, after = side == -1, side == 1
        n_before = np.bincount(pid[before], minlength=nparts)
        n_after = np.bincount(pid[after], minlength=nparts)
        # the next level's parts: 2 q (before) and 2 q + 1 (after) of the q-th cut part, each
        # keeping its cells' order (a stable sort of the cells by their new part)
        half = np.flatnonzero(before | after)
        key = 2 * (np.cumsum(cut) - 1)[pid[half]] + after[half]
        order = np.argsort(key, kind="stable")
        sizes = np.stack([n_before, n_after], 1)[cut].ravel()
        lo_next = np.stack([lo, lo + n_before], 1)[cut].ravel()
        present = sizes > 0  # a half may be empty: number the parts left 0, 1, ...
        lo = lo_next[present]
        pid = (np.cumsum(present) - 1)[key[order]]
        half = half[order]
        idx, r, c = idx[half], r[half], c[half]
    perm = np.empty(n, dtype=np.int64)
    perm[pos] = np.arange(n, dtype=np.int64)
    return perm


def _rank_in_part(
    mask: NDArray[np.bool_], per_part: NDArray[np.int64], count: NDArray[np.int64]
) -> NDArray[np.int64]:
    """For cells grouped by part: each ``mask`` cell's rank among its part's ``mask`` cells."""
    return np.cumsum(mask) - 1 - np.repeat(np.cumsum(per_part) - per_part, count)


def _best_line(
    coord: NDArray[np.int64],
    pid: NDArray[np.int64],
    starts: NDArray[np.int64],
    count: NDArray[np.int64],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Per part: the balanced line with the fewest cells, its cells (``_NONE``: no such line)
    and the part's extent along ``coord``.

    A histogram of each part's cells over ``coord`` (all parts in one array, each over its own
    extent) gives, for every line, the cells before, on and after it.
    """
    nparts = len(count)
    lo = np.minimum.reduceat(coord, starts)
    hi = np.maximum.reduceat(coord, starts)
    span = hi - lo + 1
    base = np.cumsum(span) - span
    hist = np.bincount((base - lo)[pid] + coord, minlength=int(span.sum()))
    part = np.repeat(np.arange(nparts), span)
    cum = np.cumsum(hist)
    before = cum - hist - (cum - hist)[base][part]
    after = count[part] - before - hist
    need = np.ceil(BALANCE * count[part])
    ok = (before >= need) & (after >= need)
    key = np.where(ok, hist * _WEIGHT + np.abs(before - after), _NONE)
    best = np.minimum.reduceat(key, base)
    at = np.flatnonzero(key == best[part])
    which, first = np.unique(part[at], return_index=True)
    line = np.zeros(nparts, dtype=np.int64)
    size = np.full(nparts, _NONE, dtype=np.int64)
    found = best[which] < _NONE
    which, t = which[found], at[first][found]
    line[which] = lo[which] + t - base[which]
    size[which] = hist[t]
    return line, size, span - 1
