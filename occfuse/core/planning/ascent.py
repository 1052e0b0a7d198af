"""The walk: strict ascent along the potential to the goal, completed by search on a stall."""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from occfuse.core.planning.obstacles import Cell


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
