"""The solver table: ``exact``, ``fast`` (coarse-to-fine tube) and ``paper-gs`` (Gauss-Seidel).

Every solver has the signature :data:`Solver`; :data:`SOLVERS` maps the names of
:data:`occfuse.core.planning.SOLVERS` (the ``--solver`` choices) to them.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from occfuse.core.planning.ascent import ascend
from occfuse.core.planning.harmonic import Field, Progress, coarsen, no_progress, solve_exact
from occfuse.core.planning.obstacles import Cell, components

_COARSE_SIDE = 256  # fast: blocks a side of the coarse grid, at most
_TUBE = 6  # fast: half-width of the tube around the coarse path, in blocks


class Solver(Protocol):
    """``solver(free, factor, goal, start, progress, partial) -> Field``; see
    :func:`solve_exact`.

    ``progress(fraction)`` is called as the solve goes on (fractions non-decreasing, 1 at the
    end). With ``partial`` a solver may leave cells whose U lies below U(start) unsolved
    (``-inf``) where that cannot change the ascent's path from ``start``.
    """

    def __call__(
        self,
        free: NDArray[np.bool_],
        factor: NDArray[np.float64],
        goal: Cell,
        start: Cell,
        *,
        progress: Progress = ...,
        partial: bool = ...,
    ) -> Field: ...


def solve_fast(
    free: NDArray[np.bool_],
    factor: NDArray[np.float64],
    goal: Cell,
    start: Cell,
    progress: Progress = no_progress,
    partial: bool = False,
) -> Field:
    """``exact`` on a tube of cells around a path refined from coarse to fine.

    The coarsest grid has blocks of ``k x k`` cells (at most ``_COARSE_SIDE`` blocks a side), a
    block free when any of its cells is free (so that no connection is lost) with the mean
    ``1 - M'`` of its cells (blocked ones 0, so that a gap narrower than a block conducts less
    than open floor and the coarse path prefers wide passages); ``exact`` on it gives a coarse
    path. Then, level by level with
    blocks half as large (down to single cells), ``exact`` is solved only on the tube of
    ``_TUBE`` blocks of the previous level around the previous level's path (wider, until start
    and goal are connected in it), which gives the next path. The field returned is the exact
    one of the last (finest) tube, U = 0 outside it. Progress: each level is reported as taking
    twice the time of the one before it (a tube's cells double from level to level).
    """
    k = math.ceil(max(free.shape) / _COARSE_SIDE)
    labels = components(free)
    if k == 1 or labels[goal] != labels[start] or goal == start:
        return solve_exact(free, factor, goal, start, progress=progress, partial=partial)
    domain = labels == labels[goal]
    iterations = 0
    levels = k.bit_length() - 1  # coarse levels (k, k // 2, ... above 1); the fine tube weighs
    done = 0  # as much as all of them
    while k > 1:
        cfree, cfactor = coarsen(domain, factor, k, mean=True)
        cgoal, cstart = (goal[0] // k, goal[1] // k), (start[0] // k, start[1] // k)
        coarse = solve_exact(cfree, cfactor, cgoal)
        iterations += coarse.iterations
        cpath, _ = ascend(coarse.log_u, cfree, cstart, cgoal)
        domain = _tube(cpath, cfree.shape, k, domain, start, goal)
        k //= 2
        done += 1
        progress(0.5 * (2.0**done - 1) / (2.0**levels - 1))

    def fine_progress(fraction: float) -> None:
        progress(0.5 + 0.5 * fraction)

    fine = solve_exact(free, factor, goal, start, domain, progress=fine_progress, partial=partial)
    return Field(fine.log_u, iterations + fine.iterations)


def _tube(
    cpath: NDArray[np.int64],
    cshape: tuple[int, int],
    k: int,
    mine: NDArray[np.bool_],
    start: Cell,
    goal: Cell,
) -> NDArray[np.bool_]:
    """The cells of ``mine`` within ``_TUBE`` blocks of ``k`` cells of a coarse path (more, until
    start and goal are connected in it)."""
    width = _TUBE
    while width < max(cshape):
        near = _near_path(cpath, cshape, width)
        tube = np.repeat(np.repeat(near, k, axis=0), k, axis=1)
        domain = tube[: mine.shape[0], : mine.shape[1]] & mine
        lab = components(domain)
        if lab[start] == lab[goal]:
            return domain
        width *= 2
    return mine


def _near_path(cpath: NDArray[np.int64], cshape: tuple[int, int], width: int) -> NDArray[np.bool_]:
    """Cells whose centre lies within ``width`` of a path cell's centre.

    The path's cells each mark the disc of that radius around them (the path is short beside
    the grid); a distance transform of the grid when that would be more work.
    """
    i, j = np.mgrid[-width : width + 1, -width : width + 1]
    inside = i * i + j * j <= width * width
    di, dj = i[inside], j[inside]
    if len(cpath) * len(di) > cshape[0] * cshape[1]:
        on_path = np.zeros(cshape, bool)
        on_path[cpath[:, 0], cpath[:, 1]] = True
        out: NDArray[np.bool_] = ndimage.distance_transform_edt(~on_path) <= width
        return out
    rows = (cpath[:, :1] + di).ravel()
    cols = (cpath[:, 1:] + dj).ravel()
    keep = (rows >= 0) & (rows < cshape[0]) & (cols >= 0) & (cols < cshape[1])
    near = np.zeros(cshape, bool)
    near[rows[keep], cols[keep]] = True
    return near


def solve_paper_gs(
    free: NDArray[np.bool_],
    factor: NDArray[np.float64],
    goal: Cell,
    start: Cell,
    progress: Progress = no_progress,
    partial: bool = False,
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
    every = max(1, iterations // 100)
    for it in range(iterations):
        for colour in (red, black):
            for a, b in colour:
                _gs_update(u, coef, a, b)
            u[gr, gc] = 1.0
        if (it + 1) % every == 0:
            progress((it + 1) / iterations)
    u[gr, gc] = 1.0
    progress(1.0)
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
