"""A geometric nested-dissection ordering of grid cells, for sparse direct solves.

On a 4-neighbour grid graph, the cells on one row (or column) separate those above it from
those below it. :func:`nested_dissection` bisects the cells recursively by such lines through
their median and numbers each separator after both halves, which keeps the sparse factor of a
grid Laplacian on a two-dimensional region small (fill ``O(n log n)``, work ``O(n^1.5)``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

LEAF = 8  # parts of at most this many cells are not cut further


def nested_dissection(
    rows: NDArray[np.int64], cols: NDArray[np.int64], leaf: int = LEAF
) -> NDArray[np.int64]:
    """The elimination order of the cells at (``rows``, ``cols``): ``perm[k]`` is the k-th.

    Each part of more than ``leaf`` cells is cut across its longer side by the grid line through
    its median cell: the cells before the line take the first positions of the part, those after
    it the next ones and the cells on the line (which separate the two, for 4-neighbour
    adjacency) the last ones. All parts of one level are cut at once (no per-cell loops).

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
        rspan = np.maximum.reduceat(r, starts) - np.minimum.reduceat(r, starts)
        cspan = np.maximum.reduceat(c, starts) - np.minimum.reduceat(c, starts)
        coord = np.where(np.repeat(rspan >= cspan, count), r, c)
        # by part, then along the side to cut (stable: as np.lexsort((coord, pid)))
        order = np.argsort(pid * (int(coord.max()) - int(coord.min()) + 1) + coord, kind="stable")
        idx, r, c, coord, pid = idx[order], r[order], c[order], coord[order], pid[order]
        rank = np.arange(len(idx)) - np.repeat(starts, count)
        cut = count > leaf
        side = np.sign(coord - np.repeat(coord[starts + count // 2], count))  # -1, 0 (line), 1
        side[~np.repeat(cut, count)] = -2  # the cells of parts not cut keep their order
        kept = side == -2
        pos[idx[kept]] = lo[pid[kept]] + rank[kept]
        nparts = len(starts)
        n_before = np.bincount(pid[side == -1], minlength=nparts)
        on = side == 0
        n_on = np.bincount(pid[on], minlength=nparts)
        on_rank = np.cumsum(on) - 1 - np.repeat(np.cumsum(n_on) - n_on, count)
        pos[idx[on]] = (lo + count - n_on)[pid[on]] + on_rank[on]
        # the two halves of each cut part q are the next level's parts 2 q and 2 q + 1
        q = np.cumsum(cut) - 1
        lo_next = np.empty(2 * int(cut.sum()), dtype=np.int64)
        lo_next[0::2] = lo[cut]
        lo_next[1::2] = (lo + n_before)[cut]
        half = np.abs(side) == 1
        pid = 2 * q[pid[half]] + (side[half] == 1)
        new = np.r_[True, pid[1:] != pid[:-1]] if len(pid) else np.zeros(0, bool)
        lo = lo_next[pid[new]]  # a half may be empty: number the parts left 0, 1, ...
        pid = np.cumsum(new) - 1
        idx, r, c = idx[half], r[half], c[half]
    perm = np.empty(n, dtype=np.int64)
    perm[pos] = np.arange(n, dtype=np.int64)
    return perm
