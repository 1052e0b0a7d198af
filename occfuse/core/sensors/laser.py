"""The laser rangefinder's inverse model: free along each beam, occupied at its end.

For a scan taken at sensor pose (x, y, θ) with beams at angles ``a_i`` and ranges ``r_i``:

- a reading with ``range_min <= r < range_max`` frees the cells its beam crosses before the end
  and marks the cell of the end point occupied (``l_occ``); nothing beyond is touched;
- a max-range reading (``inf`` or ``>= range_max``) frees its beam up to ``clear_range`` and
  marks nothing;
- NaN, negative, ``-inf`` and ``< range_min`` readings, and beams at a non-finite angle, are
  skipped and counted.

Each cell is updated at most once per scan, and a cell that one beam hits and another passes
ends as a hit, so thin obstacles are not erased by neighbouring beams. Free space is rasterised
per scan with OpenCV into a uint8 mask on a window around the scan: the wedge between each pair
of neighbouring beams out to the shorter of their two ranges less one cell (one polygon for the
whole scan, so no cell is freed beyond where either bounding beam ended), plus, for a beam that
reaches further than its two wedges, its line from just inside them to its end. The mask is then
added to the grid in one pass (:meth:`~occfuse.core.mapping.LogOddsMap.add_scan`). No per-beam
Python loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from occfuse.core.mapping import LogOddsMap, logit

SHIFT = 4  # OpenCV sub-pixel bits
ABSURD_RANGE_M = 1e9  # a finite reading beyond this is corrupt, not a distance (laser and sonar)
_ONE = 1 << SHIFT


@dataclass(frozen=True)
class LaserModel:
    """Parameters of the laser model (log-odds per reading; ``weight`` scales both)."""

    p_occ: float = 0.75
    p_free: float = 0.35
    clear_range: float = 4.0  # m: how far a max-range reading frees space
    weight: float = 1.0
    blind_fraction: float = 0.95  # a scan with this share of max-range beams is skipped as blind

    def __post_init__(self) -> None:
        if not 0.5 < self.p_occ < 1.0 or not 0.0 < self.p_free < 0.5:
            raise ValueError("laser needs 0.5 < p_occ < 1 and 0 < p_free < 0.5")
        if self.clear_range < 0 or self.weight <= 0:
            raise ValueError("laser clear_range must be >= 0 and weight > 0")
        if not 0 < self.blind_fraction <= 1:
            raise ValueError("laser blind_fraction must lie in (0, 1] (1: integrate every scan)")


@dataclass
class ReadingStats:
    """Counts of readings by what happened to them."""

    used: int = 0
    max_range: int = 0
    invalid: int = 0
    outside: int = 0  # of ``used``: hits whose end point lies beyond the grid (beam freed only)

    def add(self, other: ReadingStats) -> None:
        """Accumulate another count."""
        self.used += other.used
        self.max_range += other.max_range
        self.invalid += other.invalid
        self.outside += other.outside


def classify(
    ranges: np.ndarray, range_min: float, range_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """Masks of hits (usable end points) and max-range readings; the rest is invalid.

    A hit is finite, positive, ``>= range_min``, ``< range_max`` and at most
    :data:`ABSURD_RANGE_M`; a max-range reading is ``+inf`` or finite ``>= range_max``; NaN,
    negative, ``-inf`` and absurdly long readings are neither. A ``range_max`` that is not
    positive (an unset field) bounds nothing: every finite positive reading up to the absurd
    limit is a hit and only ``+inf`` is max range. A NaN ``range_min`` or ``range_max`` is a
    corrupt header: every reading of the scan is invalid (as for the sonar).
    """
    r = np.asarray(ranges, np.float64)
    if math.isnan(range_min) or math.isnan(range_max):
        none = np.zeros(r.shape, bool)
        return none, none.copy()
    top = range_max if range_max > 0 else math.inf
    # comparisons with NaN are False, and r < top excludes +inf
    hit = (r >= range_min) & (r < top) if range_min > 0 else (r > 0) & (r < top)
    hit &= r <= ABSURD_RANGE_M
    maxr = r >= range_max if range_max > 0 else r == np.inf
    if range_max > ABSURD_RANGE_M:  # then only +inf, not an absurd finite value, is "max range"
        maxr = r == np.inf
    return hit, maxr


def is_blind(ranges: np.ndarray, range_min: float, range_max: float, model: LaserModel) -> bool:
    """Whether a scan is a blind laser's: at least ``model.blind_fraction`` of its (10 or more)
    beams at max range.

    A blind laser (every beam at max range while surfaces are in range: a covered window, a
    failed receiver) would wipe the map with free space, so such a scan is not integrated.
    """
    _, maxr = classify(ranges, range_min, range_max)
    return bool(maxr.size >= 10 and np.count_nonzero(maxr) / maxr.size >= model.blind_fraction)


def integrate_scan(
    grid: LogOddsMap,
    pose: tuple[float, float, float],
    angles: np.ndarray,
    ranges: np.ndarray,
    range_min: float,
    range_max: float,
    model: LaserModel,
) -> ReadingStats:
    """Update ``grid`` with one scan seen from the sensor pose ``pose`` (x, y, θ) in the world.

    ``angles`` (n,) are beam angles in the sensor frame, ``ranges`` (n,) metres.

    Raises
    ------
    ValueError
        The pose is not finite (poses are checked where they are read; this guards the rest).
    """
    if not all(math.isfinite(v) for v in pose):
        raise ValueError(f"laser pose must be finite, got {pose}")
    r = np.asarray(ranges, np.float64)
    a = np.asarray(angles, np.float64) + pose[2]
    hit, maxr = classify(r, range_min, range_max)
    if not np.isfinite(a).all():  # a corrupt angle_min / angle_increment: those beams are invalid
        hit &= np.isfinite(a)
        maxr &= np.isfinite(a)
        a = np.nan_to_num(a)
    n_hit, n_max = int(np.count_nonzero(hit)), int(np.count_nonzero(maxr))
    stats = ReadingStats(n_hit, n_max, r.size - n_hit - n_max)
    if n_hit + n_max == 0:
        return stats
    spec = grid.spec
    res, (ox, oy) = spec.resolution_m, spec.origin_m
    r = np.where(hit, r, 0.0)
    # max-range readings clear to clear_range, or to a shorter range_max (a header whose
    # range_max is not positive says nothing about how far that is)
    r[maxr] = min(model.clear_range, range_max) if range_max > 0 else model.clear_range
    # end points in cells from the grid origin (cell (i, j)'s centre is at (j + 0.5, i + 0.5))
    k = 1.0 / res
    gx, gy = (pose[0] - ox) * k, (pose[1] - oy) * k
    ux, uy = np.cos(a) * k, np.sin(a) * k
    ex, ey = gx + r * ux, gy + r * uy
    use = hit | maxr
    eu, fu = ex[use], ey[use]
    rows, cols = spec.shape
    c0 = max(math.floor(min(eu.min(), gx)) - 1, 0)
    r0 = max(math.floor(min(fu.min(), gy)) - 1, 0)
    c1 = min(math.floor(max(eu.max(), gx)) + 1, cols - 1)
    r1 = min(math.floor(max(fu.max(), gy)) + 1, rows - 1)
    if c1 < c0 or r1 < r0:
        stats.outside = n_hit
        return stats
    h, w = r1 - r0 + 1, c1 - c0 + 1
    # drawn out to just past the window's farthest corner: the same cells, and no overflow of
    # OpenCV's int32 coordinates for an absurd reading (a 10^8 m "hit" with range_max = inf)
    far = (math.hypot(max(gx - c0, c1 + 1 - gx), max(gy - r0, r1 + 1 - gy)) + 2.0) * res
    rd = np.minimum(r, far)
    # canvas coordinates in OpenCV fixed point: the window's cell (0, 0) has its centre at (0, 0)
    px, py = (gx - c0 - 0.5) * _ONE, (gy - r0 - 0.5) * _ONE
    ux *= _ONE
    uy *= _ONE
    left, right = _wedge_radii(a, rd, res)
    free = np.zeros((h, w), np.uint8)
    fan = np.empty((r.size, 2, 2), np.float64)
    fan[:, 0, 0], fan[:, 1, 0] = px + left * ux, px + right * ux
    fan[:, 0, 1], fan[:, 1, 1] = py + left * uy, py + right * uy
    cv2.fillPoly(
        free, [np.rint(fan).astype(np.int32).reshape(-1, 2)], 1, lineType=cv2.LINE_8, shift=SHIFT
    )
    # beams reaching more than a cell beyond the fan: their line from just inside it to the end
    reach = np.maximum(left, right)
    spike = np.flatnonzero(use & (rd - res > reach + 1e-9))
    if spike.size:
        back, su, sv, rs = np.maximum(reach[spike] - res, 0.0), ux[spike], uy[spike], rd[spike]
        seg = np.empty((spike.size, 2, 2), np.float64)
        seg[:, 0, 0], seg[:, 0, 1] = px + back * su, py + back * sv
        seg[:, 1, 0], seg[:, 1, 1] = px + rs * su, py + rs * sv
        cv2.polylines(
            free,
            list(np.rint(seg).astype(np.int32)),
            False,
            1,
            thickness=1,
            lineType=cv2.LINE_8,
            shift=SHIFT,
        )
    fc, fr = np.floor(ex[hit]) - c0, np.floor(ey[hit]) - r0
    inside = (fr >= 0) & (fr < h) & (fc >= 0) & (fc < w)  # before the cast: hits may lie far out
    stats.outside = n_hit - int(np.count_nonzero(inside))  # (the window is within the grid)
    grid.add_scan(
        r0,
        c0,
        free,
        logit(model.p_free) * model.weight,
        fr[inside].astype(np.int64),
        fc[inside].astype(np.int64),
        logit(model.p_occ) * model.weight,
    )
    return stats


def _is_full_circle(a: np.ndarray) -> bool:
    """Whether the beams go all the way round (the fan then closes on itself)."""
    if a.size < 3:
        return False
    first, second, last = float(a[0]), float(a[1]), float(a[-1])  # (floats: inf, no warning)
    step = second - first  # negative for a scan that turns clockwise
    return abs(abs((last - first) + step) - 2 * math.pi) < 1e-6


def _wedge_radii(a: np.ndarray, r: np.ndarray, res: float) -> tuple[np.ndarray, np.ndarray]:
    """How far the free fan reaches on each beam, at its left and its right wedge.

    The wedge between neighbouring beams ``i`` and ``i + 1`` is freed out to
    ``min(r[i], r[i+1]) - res`` (``r`` is 0 for an unusable beam), so no cell is freed beyond
    where either beam bounding it ended. Beam ``i`` carries two vertices of the fan polygon, at
    the radius of the wedge on either side of it. A scan under 360 degrees closes through the
    sensor.
    """
    n = r.size
    right = np.empty(n)
    left = np.empty(n)
    np.minimum(r[:-1], r[1:], out=right[:-1])
    full = _is_full_circle(a)
    right[-1] = min(r[-1], r[0]) if full else 0.0
    right -= res
    np.maximum(right, 0.0, out=right)
    left[1:] = right[:-1]
    left[0] = right[-1] if full else 0.0
    return left, right
