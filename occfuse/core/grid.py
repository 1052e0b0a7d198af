"""Occupancy grids in memory: the cell geometry (:class:`GridSpec`) and the grid itself.

A grid is a float32 array of occupancy probability ``P`` (0 free, 1 occupied, 0.5 unknown)
indexed ``[row, col]``, with row 0 at ``origin_y`` (the bottom) and col 0 at ``origin_x``, plus
its :class:`GridSpec`. Cell ``(r, c)`` covers
``[ox + c·res, ox + (c+1)·res) × [oy + r·res, oy + (r+1)·res)``.
Mapping code keeps log-odds internally (:func:`prob_to_logodds`, :func:`logodds_to_prob`, both
clamped); files hold probabilities. This module is pure: numpy only, no files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from occfuse.errors import GridError, UsageError

PROB_CLAMP = 0.001
"""Default clamp: probabilities are held in ``[PROB_CLAMP, 1 - PROB_CLAMP]`` (|l| <= 6.907)."""

UNKNOWN = 0.5
"""Occupancy probability of a cell nothing is known about."""

ALIGN_TOL = 1e-6
"""Default tolerance of :meth:`GridSpec.aligned_with`, as a fraction of one cell."""

_COMMON_SPEC_HINT = (
    "rebuild the grids on a common spec: the same resolution_m and origins a whole number "
    "of cells apart"
)


MIN_RESOLUTION_M = 1e-6
"""The finest cell a grid may have (a micrometre; finer is a unit or file error)."""
MAX_RESOLUTION_M = 1e4
"""The coarsest cell a grid may have (10 km)."""
MAX_COORDINATE_M = 1e9
"""How far from its frame's origin a grid may lie (the Earth is 1.3e7 m across): beyond, a
float64 coordinate no longer resolves a fine cell."""


def _finite_pair(value: Any) -> tuple[float, float]:
    """``value`` as a pair of finite floats, or a :class:`GridError`."""
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError) as err:
        raise GridError(f"origin_m must be two numbers (x, y), got {value!r}") from err
    if not (math.isfinite(x) and math.isfinite(y)):
        raise GridError(f"origin_m must be finite, got ({x}, {y})")
    return x, y


def _positive_shape(value: Any) -> tuple[int, int]:
    """``value`` as (rows, cols) of positive ints, or a :class:`GridError`."""
    try:
        dims = tuple(value)
    except TypeError as err:
        raise GridError(f"shape must be (rows, cols), got {value!r}") from err
    ok = len(dims) == 2 and all(
        isinstance(d, (int, np.integer)) and not isinstance(d, (bool, np.bool_)) and d > 0
        for d in dims
    )
    if not ok:
        raise GridError(f"shape must be two positive integers (rows, cols), got {value!r}")
    return int(dims[0]), int(dims[1])


CELL_SNAP = 1e-9  # cells: a coordinate this close below a cell border lies on it


def cell_floor(v: ArrayLike) -> NDArray[np.float64]:
    """``floor`` of coordinates in cells, a point on a border in the cell above it.

    ``(0.95 + 0.5) / 0.05`` is 28.999999999999996 in floating point: a bare floor would put a
    point on the border of cells 28 and 29 (where paths on a coarser grid's centres lie, and
    starts given in round metres) in 28 or 29 by rounding noise. Within :data:`CELL_SNAP` cells
    below a border counts as on it.
    """
    return np.floor(np.asarray(v, dtype=np.float64) + CELL_SNAP)


@dataclass(frozen=True)
class GridSpec:
    """Where a grid's cells are: origin of cell (0, 0)'s corner, cell size and shape.

    Parameters
    ----------
    origin_m
        World (``map``) coordinates (x, y) in metres of the lower-left corner of cell (0, 0).
    resolution_m
        Side of a square cell in metres; finite and positive.
    shape
        (rows, cols); rows go along +y, cols along +x.

    Raises
    ------
    GridError
        A value is out of range.
    """

    origin_m: tuple[float, float]
    resolution_m: float
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin_m", _finite_pair(self.origin_m))
        object.__setattr__(self, "shape", _positive_shape(self.shape))
        try:
            res = float(self.resolution_m)
        except (TypeError, ValueError) as err:
            raise GridError(f"resolution_m must be a number, got {self.resolution_m!r}") from err
        if not (math.isfinite(res) and res > 0.0):
            raise GridError(f"resolution_m must be finite and positive, got {res}")
        if not MIN_RESOLUTION_M <= res <= MAX_RESOLUTION_M:
            raise GridError(
                f"resolution_m {res:g} is outside {MIN_RESOLUTION_M:g}..{MAX_RESOLUTION_M:g} m "
                "(a cell's side in metres)"
            )
        object.__setattr__(self, "resolution_m", res)
        (x, y), (rows, cols) = self.origin_m, self.shape
        far = max(abs(x), abs(y), abs(x + cols * res), abs(y + rows * res))
        if far > MAX_COORDINATE_M:
            raise GridError(
                f"the grid reaches {far:.3g} m from its frame's origin, more than "
                f"{MAX_COORDINATE_M:g} m (origin ({x:g}, {y:g}), {rows}x{cols} cells of {res:g} m)"
            )

    def __str__(self) -> str:
        (x, y), (rows, cols) = self.origin_m, self.shape
        res = self.resolution_m
        return f"GridSpec(origin ({x:.10g}, {y:.10g}) m, resolution {res:.10g} m, {rows}x{cols})"

    @classmethod
    def from_bounds(
        cls, xmin: float, ymin: float, xmax: float, ymax: float, resolution: float
    ) -> GridSpec:
        """The smallest spec with origin ``(xmin, ymin)`` whose cells cover the bounds.

        A side within 1e-9 cells of a whole number of cells is not rounded up, so
        ``from_bounds(0, 0, 1, 1, 0.1)`` has shape (10, 10) despite ``1 / 0.1 > 10``.

        Raises
        ------
        GridError
            The bounds are empty or the resolution is not positive.
        """
        if not (xmax > xmin and ymax > ymin):
            raise GridError(f"empty bounds x [{xmin}, {xmax}], y [{ymin}, {ymax}]")
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise GridError(f"resolution must be finite and positive, got {resolution}")
        cols = math.ceil((xmax - xmin) / resolution - 1e-9)
        rows = math.ceil((ymax - ymin) / resolution - 1e-9)
        return cls((xmin, ymin), resolution, (max(rows, 1), max(cols, 1)))

    @property
    def width_m(self) -> float:
        """Extent along x in metres (``cols · resolution``)."""
        return self.shape[1] * self.resolution_m

    @property
    def height_m(self) -> float:
        """Extent along y in metres (``rows · resolution``)."""
        return self.shape[0] * self.resolution_m

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) in metres of the area the cells cover."""
        x, y = self.origin_m
        return x, y, x + self.width_m, y + self.height_m

    def world_to_cell(
        self, x: ArrayLike, y: ArrayLike
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(row, col) of the cells holding world points; may lie outside (see :meth:`contains`).

        Parameters
        ----------
        x, y
            World coordinates in metres, any broadcastable shapes; must be finite.

        Returns
        -------
        row, col
            int64 arrays of the broadcast shape:
            ``floor((y - oy) / res)`` and ``floor((x - ox) / res)``, a point on a cell border
            in the cell above it however the division rounds (see :func:`cell_floor`).
        """
        ox, oy = self.origin_m
        col = cell_floor((np.asarray(x, dtype=np.float64) - ox) / self.resolution_m)
        row = cell_floor((np.asarray(y, dtype=np.float64) - oy) / self.resolution_m)
        row, col = np.broadcast_arrays(row, col)
        return row.astype(np.int64), col.astype(np.int64)

    def cell_to_world(
        self, row: ArrayLike, col: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World (x, y) in metres of cell centres; the inverse of :meth:`world_to_cell`."""
        ox, oy = self.origin_m
        x = ox + (np.asarray(col, dtype=np.float64) + 0.5) * self.resolution_m
        y = oy + (np.asarray(row, dtype=np.float64) + 0.5) * self.resolution_m
        x, y = np.broadcast_arrays(x, y)
        return x, y

    def contains(self, row: ArrayLike, col: ArrayLike) -> NDArray[np.bool_]:
        """Boolean mask of the (row, col) indices that lie inside the grid."""
        r, c = np.asarray(row), np.asarray(col)
        return (r >= 0) & (r < self.shape[0]) & (c >= 0) & (c < self.shape[1])

    def aligned_with(self, other: GridSpec, tol: float = ALIGN_TOL) -> bool:
        """Whether ``other`` has the same cells, shifted by a whole number of cells.

        Parameters
        ----------
        other
            The spec to compare with; its shape does not matter.
        tol
            Allowed mismatch of resolution and of origin offset, as a fraction of one cell.
        """
        res = self.resolution_m
        if abs(other.resolution_m - res) > tol * res:
            return False
        offset = (np.asarray(other.origin_m) - np.asarray(self.origin_m)) / res
        return bool(np.all(np.abs(offset - np.round(offset)) <= tol))

    def cell_offset(self, other: GridSpec) -> tuple[int, int]:
        """(row, col) of this spec's cell where ``other``'s cell (0, 0) lies (aligned specs)."""
        ox, oy = self.origin_m
        return (
            round((other.origin_m[1] - oy) / self.resolution_m),
            round((other.origin_m[0] - ox) / self.resolution_m),
        )


def _check_clamp(clamp: float) -> float:
    """``clamp`` if it is in (0, 0.5), else a :class:`UsageError`."""
    if not 0.0 < clamp < 0.5:
        raise UsageError(f"probability clamp must be in (0, 0.5), got {clamp}")
    return clamp


def _float_array(values: ArrayLike) -> NDArray[np.floating[Any]]:
    """``values`` as an array of its own float dtype, or float64 if it is not a float."""
    arr = np.asarray(values)
    return arr if arr.dtype.kind == "f" else arr.astype(np.float64)


def prob_to_logodds(p: ArrayLike, clamp: float = PROB_CLAMP) -> NDArray[np.floating[Any]]:
    """Log-odds ``l = ln(P / (1 - P))`` of probabilities clipped to ``[clamp, 1 - clamp]``.

    The clip keeps ``|l| <= ln((1 - clamp) / clamp)`` (6.907 by default), so a cell can always
    be changed by later evidence. Float inputs keep their dtype; others become float64.

    Raises
    ------
    UsageError
        ``clamp`` is not in (0, 0.5).
    """
    c = _check_clamp(clamp)
    q = np.clip(_float_array(p), c, 1.0 - c)
    return np.log(q / (1.0 - q))


def logodds_to_prob(logodds: ArrayLike, clamp: float = PROB_CLAMP) -> NDArray[np.floating[Any]]:
    """Probability ``P = 1 / (1 + exp(-l))`` of log-odds clipped to the same limits.

    The result lies in ``[clamp, 1 - clamp]``; the clip also keeps ``exp`` from overflowing.

    Raises
    ------
    UsageError
        ``clamp`` is not in (0, 0.5).
    """
    limit = math.log((1.0 - _check_clamp(clamp)) / clamp)
    lo = np.clip(_float_array(logodds), -limit, limit)
    return 1.0 / (1.0 + np.exp(-lo))


def _bad_cells(mask: NDArray[np.bool_]) -> str:
    """'N cells, first at [r, c]' for the true cells of ``mask``."""
    first = tuple(int(i) for i in np.argwhere(mask)[0])
    return f"{int(mask.sum())} cell(s), first at {list(first)}"


@dataclass(frozen=True, eq=False)
class Grid:
    """An occupancy grid: probabilities plus the spec that places them in the world.

    Parameters
    ----------
    occupancy
        (rows, cols) occupancy probabilities in [0, 1], 0.5 unknown; coerced to float32
        (not copied when it already is float32).
    spec
        The cell geometry; ``spec.shape`` must equal ``occupancy.shape``.
    frame_id
        The world frame the spec is in.
    meta
        Provenance, JSON-serialisable (it is written into every file).

    Raises
    ------
    GridError
        Shape mismatch, non-finite values or values outside [0, 1].
    """

    occupancy: NDArray[np.floating[Any]]  # float32 once constructed
    spec: GridSpec
    frame_id: str = "map"
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        try:
            occ = np.asarray(self.occupancy, dtype=np.float32)
        except (TypeError, ValueError) as err:
            raise GridError("occupancy is not a numeric array") from err
        if not isinstance(self.spec, GridSpec):
            raise GridError(f"spec must be a GridSpec, got {type(self.spec).__name__}")
        if occ.shape != self.spec.shape:
            raise GridError(f"occupancy shape {occ.shape} does not match {self.spec}")
        _check_probabilities(occ)
        if not isinstance(self.frame_id, str) or not self.frame_id:
            raise GridError(f"frame_id must be a non-empty string, got {self.frame_id!r}")
        if not isinstance(self.meta, dict):
            raise GridError(f"meta must be a dict, got {type(self.meta).__name__}")
        object.__setattr__(self, "occupancy", occ)

    @classmethod
    def unknown(cls, spec: GridSpec, frame_id: str = "map") -> Grid:
        """A grid of ``spec`` with every cell unknown (P = 0.5)."""
        return cls(np.full(spec.shape, UNKNOWN, dtype=np.float32), spec, frame_id)


def _check_probabilities(occ: NDArray[np.float32]) -> None:
    """Raise :class:`GridError` unless every value is finite and in [0, 1]."""
    if occ.size == 0 or (occ.min() >= 0.0 and occ.max() <= 1.0):  # NaN fails: no copy if fine
        return
    bad = ~np.isfinite(occ)
    if bad.any():
        raise GridError(f"occupancy holds NaN or infinite values in {_bad_cells(bad)}")
    bad = (occ < 0.0) | (occ > 1.0)
    if bad.any():
        raise GridError(f"occupancy outside [0, 1] in {_bad_cells(bad)}")


def _overlap(offset: int, n_src: int, n_dst: int) -> tuple[slice, slice]:
    """Source and destination slices along one axis when source index 0 lands on ``offset``."""
    start, stop = max(offset, 0), min(offset + n_src, n_dst)
    stop = max(stop, start)
    return slice(start - offset, stop - offset), slice(start, stop)


def align_to(grid: Grid, spec: GridSpec, tol: float = ALIGN_TOL) -> Grid:
    """``grid`` resampled onto ``spec`` by cropping and padding with unknown (0.5).

    Only aligned specs are accepted (same resolution, origins a whole number of cells apart,
    see :meth:`GridSpec.aligned_with`), so no value is interpolated. ``frame_id`` and a copy of
    ``meta`` are kept.

    Raises
    ------
    GridError
        The specs are not aligned; the message names both and how to rebuild them.
    """
    if not spec.aligned_with(grid.spec, tol):
        raise GridError(f"{grid.spec} does not fit {spec}", hint=_COMMON_SPEC_HINT)
    dr, dc = spec.cell_offset(grid.spec)
    src_r, dst_r = _overlap(dr, grid.spec.shape[0], spec.shape[0])
    src_c, dst_c = _overlap(dc, grid.spec.shape[1], spec.shape[1])
    out = np.full(spec.shape, UNKNOWN, dtype=np.float32)
    out[dst_r, dst_c] = grid.occupancy[src_r, src_c]
    return Grid(out, spec, grid.frame_id, dict(grid.meta))


def resample_nearest(grid: Grid, spec: GridSpec) -> Grid:
    """``grid`` on the cells of ``spec``: each cell takes the value of the grid cell its centre
    falls in (0.5 outside the grid); an aligned spec of the same resolution is cropped/padded.
    """
    if grid.spec.resolution_m == spec.resolution_m and grid.spec.aligned_with(spec):
        return align_to(grid, spec)
    rows, cols = np.indices(spec.shape)
    x, y = spec.cell_to_world(rows, cols)
    r, c = grid.spec.world_to_cell(x, y)
    inside = grid.spec.contains(r, c)
    occ = np.full(spec.shape, UNKNOWN, np.float32)
    occ[inside] = grid.occupancy[r[inside], c[inside]]
    return Grid(occ, spec, grid.frame_id)
