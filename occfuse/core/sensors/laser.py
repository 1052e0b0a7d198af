"""The laser rangefinder's inverse model: free along each beam, occupied at its end.

For a scan taken at sensor pose (x, y, θ) with beams at angles ``a_i`` and ranges ``r_i``:

- a reading with ``range_min <= r < range_max`` frees the cells its beam crosses before the end
  and marks the cell of the end point occupied (``l_occ``); nothing beyond is touched;
- a max-range reading (``inf`` or ``>= range_max``) frees its beam up to ``clear_range`` and
  marks nothing;
- NaN, negative, ``-inf`` and ``< range_min`` readings are skipped and counted.

Each cell is updated at most once per scan, and a cell that one beam hits and another passes
ends as a hit, so thin obstacles are not erased by neighbouring beams. Free space is rasterised
per scan with OpenCV on a window around the scan: every beam as a line, plus the fan between
neighbouring beams as one polygon out to the shortest of three neighbouring ranges less one cell
(so no free cell is set behind a surface). No per-beam Python loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from occfuse.core.mapping import LogOddsMap, logit

SHIFT = 4  # OpenCV sub-pixel bits
_ONE = 1 << SHIFT


@dataclass(frozen=True)
class LaserModel:
    """Parameters of the laser model (log-odds per reading; ``weight`` scales both)."""

    p_occ: float = 0.75
    p_free: float = 0.35
    clear_range: float = 4.0  # m: how far a max-range reading frees space
    weight: float = 1.0

    def __post_init__(self) -> None:
        if not 0.5 < self.p_occ < 1.0 or not 0.0 < self.p_free < 0.5:
            raise ValueError("laser needs 0.5 < p_occ < 1 and 0 < p_free < 0.5")
        if self.clear_range < 0 or self.weight <= 0:
            raise ValueError("laser clear_range must be >= 0 and weight > 0")


@dataclass
class ReadingStats:
    """Counts of readings by what happened to them."""

    used: int = 0
    max_range: int = 0
    invalid: int = 0

    def add(self, other: ReadingStats) -> None:
        """Accumulate another count."""
        self.used += other.used
        self.max_range += other.max_range
        self.invalid += other.invalid


def classify(ranges: np.ndarray, range_min: float, range_max: float) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Masks of hits (usable end points) and max-range readings; the rest is invalid."""
    r = np.asarray(ranges, np.float64)
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(r) & (r >= max(range_min, 0.0)) & (r < range_max) & (r > 0)
        maxr = (r == np.inf) | (np.isfinite(r) & (r >= range_max) & (range_max > 0))
    return hit, maxr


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
    """
    hit, maxr = classify(ranges, range_min, range_max)
    stats = ReadingStats(int(hit.sum()), int(maxr.sum()), int((~hit & ~maxr).sum()))
    use = hit | maxr
    if not use.any():
        return stats
    r = np.where(hit, np.asarray(ranges, np.float64), min(model.clear_range, range_max))
    r = np.where(use, r, 0.0)
    a = np.asarray(angles, np.float64) + pose[2]
    ex, ey = pose[0] + r * np.cos(a), pose[1] + r * np.sin(a)
    spec = grid.spec
    from occfuse.core.mapping import window_of

    r0, c0, h, w = window_of(spec, np.append(ex[use], pose[0]), np.append(ey[use], pose[1]))
    if h == 0 or w == 0:
        return stats
    res, (ox, oy) = spec.resolution_m, spec.origin_m

    def px(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        cx = (x - ox) / res - c0 - 0.5
        cy = (y - oy) / res - r0 - 0.5
        return np.round(np.stack([cx, cy], -1) * _ONE).astype(np.int32)

    canvas = np.zeros((h, w), np.uint8)  # 0 untouched, 1 free, 2 hit
    origin = px(np.array(pose[0]), np.array(pose[1]))
    ends = px(ex[use], ey[use])
    lines = np.stack([np.broadcast_to(origin, ends.shape), ends], axis=1)
    cv2.polylines(canvas, list(lines), False, 1, thickness=1, lineType=cv2.LINE_8, shift=SHIFT)
    _fill_fan(canvas, pose, a, r, use, res, px)
    hr, hc = spec.world_to_cell(ex[hit], ey[hit])
    inside = (hr >= r0) & (hr < r0 + h) & (hc >= c0) & (hc < c0 + w)
    canvas[hr[inside] - r0, hc[inside] - c0] = 2
    lut = np.array([0.0, logit(model.p_free), logit(model.p_occ)], np.float32) * model.weight
    grid.add(r0, c0, lut[canvas])
    return stats


def _fill_fan(
    canvas: np.ndarray, pose: tuple[float, float, float], a: np.ndarray, r: np.ndarray,
    use: np.ndarray, res: float, px: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> None:
    """Fill the fan between beams as one star-shaped polygon.

    Beam ``i``'s vertex lies at ``min(r[i-1], r[i], r[i+1]) - res`` along it (0 for an unusable
    beam), so each edge between neighbouring vertices stays inside both beams' free range: no
    cell behind a surface is freed. A scan under 360 degrees closes through the sensor.
    """
    rr = np.where(use, r, 0.0)
    full = a.size > 2 and abs(((a[-1] - a[0]) + (a[1] - a[0])) - 2 * math.pi) < 1e-6
    left = np.roll(rr, 1) if full else np.concatenate([[0.0], rr[:-1]])
    right = np.roll(rr, -1) if full else np.concatenate([rr[1:], [0.0]])
    rho = np.maximum(np.minimum(np.minimum(left, rr), right) - res, 0.0)
    xs, ys = pose[0] + rho * np.cos(a), pose[1] + rho * np.sin(a)
    if not full:
        xs, ys = np.append(xs, pose[0]), np.append(ys, pose[1])
    cv2.fillPoly(canvas, [px(xs, ys)], 1, lineType=cv2.LINE_8, shift=SHIFT)
