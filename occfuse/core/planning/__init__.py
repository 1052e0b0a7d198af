"""Path planning on an occupancy grid with a harmonic potential field (Section IV of the paper).

Preprocessing (Section IV-A). Cells with ``P > occupied`` are obstacles; cells between the
thresholds are unknown and count as obstacles unless ``unknown="free"``. Obstacles are grown by
the robot's radius: a cell is blocked when its centre lies within ``robot_radius_m`` of an
obstacle cell's centre, which is the configuration space of a disc robot planned as a point (the
paper says "erosion by the diameter"; pass the diameter as the radius for that reading). The
safe-distance softening of eq. 26, ``M_{k+1} = max(M_k, max_{3x3} M_k - step)`` with
``step = cellsize / safedistance``, converges to ``M' = max(0, 1 - step · d)`` with ``d`` the
chessboard distance to the nearest blocked cell: one distance transform, no iteration.

Potential (eq. 22-25, 27). ``U = 0`` on blocked cells and outside the grid (eq. 23; the area
beyond the grid is not grown or softened), ``U(goal) = 1`` (eq. 24) and in every other free cell
``U = (1 - M') / 4 · (sum of the four neighbours)`` (eq. 27, the fixed point of its
Gauss-Seidel form); with ``safe_distance_m = 0``, ``M' = 0`` on free cells and this is the
harmonic eq. 25. ``1 - M' >= step > 0`` on free cells, so the system is a symmetric M-matrix
and U > 0 exactly on the goal's 4-connected component. Solvers (:data:`SOLVERS`):

``exact``
    The true solution of those equations, as ``ln U`` with unlimited range. The converged field
    decays exponentially along corridors and underflows float64 on real maps, so it is computed
    in windows along the distance from the goal: each window is a sparse direct solve with its
    known boundary values rescaled to 1e300 (per connected piece), the cells beyond it set to
    0; a cell is accepted only where a bound from the maximum principle shows that the
    truncation changes it by less than 1e-12 relative, and where its value is far from
    underflow (above 1e-250 in the window's scale). Rejected cells are solved again in the next
    window. The result satisfies the equations to about 1e-12 relative in every cell, however
    small U is (a 2048 maze reaches U ~ 1e-83500). With ``partial`` it stops once the start is
    settled and every cell left is bounded below U(start): the ascent's path is then the
    whole field's, cell for cell (those cells stay at U = 0).
``fast``
    A path planned (by ``exact``) on a grid of blocks of ``k x k`` cells, at most 256 blocks a
    side, refined level by level with blocks half as large down to single cells: each level
    solves ``exact`` only on the tube of 6 blocks of the previous level around the previous
    path. The field is the exact one of the last tube (U = 0 outside it), so it is still a
    harmonic navigation function; it differs from ``exact`` away from the route.
``paper-gs``
    The paper's Gauss-Seidel iteration (red-black order, vectorised) from ``U = 0`` with as many
    iterations as the grid's longer side. It underflows and stops short on long corridors; the
    result then carries a warning.

Existence is decided exactly, by the 4-connected components of free cells (the stencil's
connectivity), never from ``U(start) == 0``. The ascent climbs to the 8-neighbour of largest U
(diagonal steps only past two free cells, no corner cutting); if it stalls on a plateau it is
completed by a breadth-first search to the nearest cell of higher U, so it always reaches the
goal. The path given (``path="gradient"``, default) follows the field's gradient instead, in
quarter-cell steps between cell centres, falling back to the ascent where it cannot go on;
``path="cells"`` is the ascent's. The package is pure: numpy and scipy only.

Modules: :mod:`~occfuse.core.planning.params` (:class:`PlanParams`),
:mod:`~occfuse.core.planning.obstacles` (thresholds, growing, softening),
:mod:`~occfuse.core.planning.harmonic` (the exact solve), :mod:`~occfuse.core.planning.ascent`
(the walk), :mod:`~occfuse.core.planning.gradient` (the walk along the gradient),
:mod:`~occfuse.core.planning.solvers` (the solver table) and
:mod:`~occfuse.core.planning.planner` (:func:`plan`, :class:`Plan`, :func:`cell_of`). This
``__init__`` imports nothing: it holds only the plain constants the command line's options need
at start-up, which must not load numpy or scipy.
"""

OCCUPIED = 0.65
"""Default threshold: a cell with ``P > OCCUPIED`` is an obstacle."""
FREE = 0.35
"""Default threshold: a cell with ``P < FREE`` is free (unknown in between)."""
PATHS = ("gradient", "cells")
"""How the path follows the field: along its gradient (default) or by 8-neighbour steps."""
SOLVERS = ("exact", "fast", "paper-gs")
"""The solvers' names, in the order of :data:`occfuse.core.planning.solvers.SOLVERS`."""
