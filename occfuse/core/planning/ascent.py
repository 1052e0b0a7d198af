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
    s, g = (start[0] + 1) * stride + start[1] + 1, (goal[0] + 1) * stride + goal[1] + 1
    path, completed, cur = [s], 0, s
    lists: tuple[list[float], list[bool]] | None = None
    moves = _moves(stride)
    while cur != g:
        nxt = _successor(lu, fr, cur, moves)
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


MOVES = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))
"""The 8 moves (rows, cols), straight ones first: of equal values the earlier move is taken."""


def _moves(stride: int) -> list[tuple[int, int, int]]:
    """:data:`MOVES` on the flat padded grid: (offset, side 1, side 2); the sides are the two
    cells beside a diagonal move (0 if straight)."""
    return [(dr * stride + dc, dr * stride, dc) if dr and dc else (dr * stride + dc, 0, 0)
            for dr, dc in MOVES]  # fmt: skip


def _successor(
    lu: NDArray[np.float64], fr: NDArray[np.bool_], cur: int, moves: list[tuple[int, int, int]]
) -> int:
    """The free 8-neighbour of strictly largest value (ties to the earlier move), or -1.

    A diagonal move needs both cells beside it free. Asked only for the cells the walk visits,
    so the walk costs the path's length, not the grid's.
    """
    best, arg = float(lu[cur]), -1
    for off, side1, side2 in moves:
        nb = cur + off
        if not fr[nb] or (side1 and not (fr[cur + side1] and fr[cur + side2])):
            continue
        val = float(lu[nb])
        if val > best:
            best, arg = val, nb
    return arg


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
