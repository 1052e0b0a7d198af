"""The path along the field's gradient: a streamline of ``ln U`` from the start to the goal.

The 8-neighbour ascent (:mod:`~occfuse.core.planning.ascent`) can only step along the axes and
the diagonals, so it leaves the field's streamlines wherever they run at another angle: it
keeps to a row until the gradient turns past 22.5 degrees, and crosses an oblique door along
the corridor's axis instead of square to the door, nearer one jamb. Following the gradient
itself, as NavFn's gradient path does, gives the path the harmonic field describes.

The gradient of ``ln U`` (the direction of U's) is taken at each cell centre by central
differences, one-sided beside a cell that is blocked (``U = 0`` there, so the field rises away
from it) or lies below U(start), normalised, and interpolated bilinearly over the cells around
the point that are neither; the walk steps a quarter cell along it. Only the field at and
above U(start) is read: the part ``exact`` settles with or without ``--potential`` (the cells
it leaves unsolved lie below U(start)), so the path is the same either way. Where the next
point would lie in a blocked cell or one outside that field (beyond ``fast``'s tube, say), or
cut the corner of a blocked cell, the walk takes one step of the ascent instead, from the cell
it is in to the 8-neighbour of largest U (as :func:`~occfuse.core.planning.ascent.ascend`).
Each point lies in a free cell (the nearest centre), so the path keeps the robot's
configuration space as the cell path does. If the walk stalls, loops or comes below U(start),
the cell path is used instead.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from occfuse.core.planning.ascent import MOVES
from occfuse.core.planning.obstacles import Cell

STEP = 0.25
"""Cells per step of the walk."""
KEEP_EVERY = 2
"""Of a run of gradient steps the path keeps every second point (half a cell apart); it keeps
every ascent step and the point before it, and the goal."""


def gradient_path(
    log_u: NDArray[np.float64],
    free: NDArray[np.bool_],
    cells: NDArray[np.int64],
) -> tuple[NDArray[np.float64], bool]:
    """The streamline from ``cells[0]`` (the start) to ``cells[-1]`` (the goal).

    ``cells`` is the ascent's path (see the module docstring); returns points (n, 2) in cell
    coordinates (row, col; whole numbers are cell centres), the start first and the goal
    last, and whether they follow the gradient (False: the walk stalled and the points are
    ``cells``). The gradient is computed only at the cells the walk passes (a few per step),
    so the walk costs the path's length, not the grid's size.
    """
    fallback = cells.astype(np.float64)
    if len(cells) < 2:  # the start is the goal
        return fallback, True
    goal = (int(cells[-1, 0]), int(cells[-1, 1]))
    walk = _Walk(log_u, free, float(log_u[cells[0, 0], cells[0, 1]]))
    limit = 8 * int(len(cells) / STEP) + 1000
    pos = (float(cells[0, 0]), float(cells[0, 1]))
    points, ascent = [pos], [True]
    for _ in range(limit):
        here = _nearest(pos)
        if here == goal:
            points.append((float(goal[0]), float(goal[1])))
            ascent.append(True)
            return _thin(points, ascent, free), True
        nxt = walk.step(pos, here)
        if nxt is None:
            return fallback, False
        pos, by_ascent = nxt
        points.append(pos)
        ascent.append(by_ascent)
    return fallback, False


def _nearest(pos: tuple[float, float]) -> Cell:
    """The cell whose centre is nearest ``pos`` (a point on a border: the cell above it)."""
    return math.floor(pos[0] + 0.5), math.floor(pos[1] + 0.5)


class _Walk:
    """One step at a time, on Python floats (the walk is sequential; the arrays are only read).

    A cell is *usable* when it is free and its ``ln U`` is finite and at least ``floor``
    (U(start)); gradients are computed at usable cells when first needed, and kept.
    """

    def __init__(self, log_u: NDArray[np.float64], free: NDArray[np.bool_], floor: float) -> None:
        self.log_u, self.free, self.floor = log_u, free, floor
        self.rows, self.cols = free.shape
        self._grad: dict[Cell, tuple[float, float]] = {}

    def _free(self, r: int, c: int) -> bool:
        return 0 <= r < self.rows and 0 <= c < self.cols and bool(self.free[r, c])

    def _value(self, r: int, c: int) -> float | None:
        """``ln U`` of a usable cell, else None."""
        if not self._free(r, c):
            return None
        u = float(self.log_u[r, c])
        return u if math.isfinite(u) and u >= self.floor else None

    def _gradient(self, cell: Cell) -> tuple[float, float]:
        """The unit gradient of ``ln U`` at a usable cell ((0, 0) where it has none)."""
        g = self._grad.get(cell)
        if g is not None:
            return g
        r, c = cell
        u = float(self.log_u[r, c])
        parts = []
        for dr, dc in ((1, 0), (0, 1)):
            up, down = self._value(r + dr, c + dc), self._value(r - dr, c - dc)
            if up is not None and down is not None:
                parts.append(0.5 * (up - down))
            elif up is not None:
                parts.append(up - u)
            elif down is not None:
                parts.append(u - down)
            else:
                parts.append(0.0)
        n = math.hypot(parts[0], parts[1])
        g = (parts[0] / n, parts[1] / n) if n > 0 else (0.0, 0.0)
        self._grad[cell] = g
        return g

    def step(self, pos: tuple[float, float], here: Cell) -> tuple[tuple[float, float], bool] | None:
        """The next point from ``pos`` (in cell ``here``) and whether it is an ascent step, or
        None if the walk is stuck. A gradient step goes only into a usable cell (else the
        ascent steps instead: out of ``fast``'s tube, say), and into a diagonal neighbour only
        with both cells beside the corner free, as an ascent step. A walk that has come below
        U(start) is stuck."""
        if self._value(*here) is None:
            return None
        nxt = self._along_gradient(pos)
        if nxt is not None:
            r, c = _nearest(nxt)
            if self._value(r, c) is not None and (
                r == here[0] or c == here[1] or (self._free(r, here[1]) and self._free(here[0], c))
            ):
                return nxt, False
        cell = self._ascent_step(here)
        return None if cell is None else (cell, True)

    def _along_gradient(self, pos: tuple[float, float]) -> tuple[float, float] | None:
        r0, c0 = math.floor(pos[0]), math.floor(pos[1])
        fr, fc = pos[0] - r0, pos[1] - c0
        vr = vc = 0.0
        for dr, dc, w in ((0, 0, (1 - fr) * (1 - fc)), (1, 0, fr * (1 - fc)),
                          (0, 1, (1 - fr) * fc), (1, 1, fr * fc)):  # fmt: skip
            cell = (r0 + dr, c0 + dc)
            if w == 0.0 or self._value(*cell) is None:
                continue  # a blocked cell, or one below U(start), carries no gradient
            gr, gc = self._gradient(cell)
            vr += w * gr
            vc += w * gc
        n = math.hypot(vr, vc)
        if n < 1e-9:
            return None
        return pos[0] + STEP * vr / n, pos[1] + STEP * vc / n

    def _ascent_step(self, here: Cell) -> tuple[float, float] | None:
        """To the free 8-neighbour of largest U above ``here``'s, as the ascent steps (its
        moves in its order, no corner cutting)."""
        r, c = here
        best, best_u = None, float(self.log_u[r, c])
        for dr, dc in MOVES:
            if not self._free(r + dr, c + dc):
                continue
            if dr and dc and not (self._free(r + dr, c) and self._free(r, c + dc)):
                continue
            u = float(self.log_u[r + dr, c + dc])
            if u > best_u:
                best, best_u = (r + dr, c + dc), u
        if best is None:
            return None
        return float(best[0]), float(best[1])


def _thin(
    points: list[tuple[float, float]], ascent: list[bool], free: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """The points :data:`KEEP_EVERY` keeps, and every point whose chord would pass a blocked
    cell: a chord joins two points in the same cell or in cells that share a side (it stays in
    them), or in diagonal cells with both cells beside the corner free. Every ascent step and
    the point before it are kept."""
    arr = np.asarray(points, dtype=np.float64)
    steps = np.asarray(ascent, dtype=bool)
    keep = np.zeros(len(arr), dtype=bool)
    keep[::KEEP_EVERY] = True
    keep |= steps
    keep[:-1] |= steps[1:]
    keep[-1] = True
    cells = np.floor(arr + 0.5).astype(np.int64)
    drop = np.flatnonzero(~keep)
    if drop.size:
        a, b = cells[drop - 1], cells[drop + 1]  # (the first and last points are kept)
        d = b - a
        diagonal = (np.abs(d).max(axis=1) == 1) & (np.abs(d).sum(axis=1) == 2)
        far = np.abs(d).max(axis=1) > 1
        side = free[a[:, 0] + d[:, 0], a[:, 1]] & free[a[:, 0], a[:, 1] + d[:, 1]]
        keep[drop[far | (diagonal & ~side)]] = True
    return arr[keep]
