"""The laser rangefinder's inverse model: free along each beam, occupied at its end.

For a scan taken at sensor pose (x, y, θ) with beams at angles ``a_i`` and ranges ``r_i``:

- a reading with ``range_min <= r < range_max`` frees the cells its beam crosses before the end
  and marks the cell of the end point occupied (``l_occ``); nothing beyond is touched;
- a max-range reading (``inf`` or ``>= range_max``) frees its beam up to ``clear_range`` and
  marks nothing;
- NaN, negative, ``-inf`` and ``< range_min`` readings are skipped and counted.

Each cell is updated at most once per scan, and a cell that one beam hits and another passes
ends as a hit, so thin obstacles are not erased by neighbouring beams. Free space is rasterised
per scan with OpenCV on a window around the scan: the fan between neighbouring beams as one
polygon out to the shortest of three neighbouring ranges less one cell (so no free cell is set
behind a surface), plus each beam's line from that polygon's edge to its end. No per-beam
Python loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from occfuse.core.mapping import LogOddsMap, logit, window_of

SHIFT = 4  # OpenCV sub-pixel bits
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
    spec = grid.spec
    res, (ox, oy) = spec.resolution_m, spec.origin_m
    r = np.where(hit, np.nan_to_num(np.asarray(ranges, np.float64)),
                 np.where(use, min(model.clear_range, range_max), 0.0))
    a = np.asarray(angles, np.float64) + pose[2]
    ca, sa = np.cos(a), np.sin(a)
    ex, ey = pose[0] + r * ca, pose[1] + r * sa
    r0, c0, h, w = window_of(spec, np.append(ex[use], pose[0]), np.append(ey[use], pose[1]))
    if h == 0 or w == 0:
        return stats
    rho = _fan_radii(a, r, use, res)
    # canvas coordinates, OpenCV fixed point: cell (0, 0)'s centre is (0, 0)
    kx, ky = _ONE / res, (ox / res + c0 + 0.5) * _ONE
    ly = (oy / res + r0 + 0.5) * _ONE
    back = np.maximum(rho - res, 0.0)  # the beam line starts a cell inside the fan
    sx, sy = (pose[0] + back * ca) * kx - ky, (pose[1] + back * sa) * kx - ly
    tx, ty = ex * kx - ky, ey * kx - ly
    lines = np.rint(np.stack([sx, sy, tx, ty], 1)[use]).astype(np.int32).reshape(-1, 2, 2)
    # draw the evidence itself on a float canvas: free first, then hits over it (hits win)
    lf = logit(model.p_free) * model.weight
    lo = logit(model.p_occ) * model.weight
    canvas = np.zeros((h, w), np.float32)
    cv2.polylines(canvas, list(lines), False, lf, thickness=1, lineType=cv2.LINE_8, shift=SHIFT)
    fx, fy = (pose[0] + rho * ca) * kx - ky, (pose[1] + rho * sa) * kx - ly
    if not _is_full_circle(a):
        fx = np.append(fx, pose[0] * kx - ky)
        fy = np.append(fy, pose[1] * kx - ly)
    fan = np.rint(np.stack([fx, fy], 1)).astype(np.int32)
    cv2.fillPoly(canvas, [fan], lf, lineType=cv2.LINE_8, shift=SHIFT)
    hc = np.floor((ex[hit] - ox) / res).astype(np.int64) - c0
    hr = np.floor((ey[hit] - oy) / res).astype(np.int64) - r0
    inside = (hr >= 0) & (hr < h) & (hc >= 0) & (hc < w)
    canvas[hr[inside], hc[inside]] = lo
    grid.add(r0, c0, canvas)
    return stats


def _is_full_circle(a: np.ndarray) -> bool:
    """Whether the beams go all the way round (the fan then closes on itself)."""
    if a.size < 3:
        return False
    step = a[1] - a[0]
    return abs((a[-1] - a[0]) + step - 2 * math.pi) < 1e-6


def _fan_radii(a: np.ndarray, r: np.ndarray, use: np.ndarray, res: float) -> np.ndarray:
    """Radius of the fan polygon's vertex on each beam.

    Beam ``i``'s vertex lies at ``min(r[i-1], r[i], r[i+1]) - res`` along it (0 for an unusable
    beam), so each edge between neighbouring vertices stays inside both beams' free range: no
    cell behind a surface is freed. A scan under 360 degrees closes through the sensor.
    """
    rr = np.where(use, r, 0.0)
    if _is_full_circle(a):
        left, right = np.roll(rr, 1), np.roll(rr, -1)
    else:
        left = np.concatenate([[0.0], rr[:-1]])
        right = np.concatenate([rr[1:], [0.0]])
    return np.maximum(np.minimum(np.minimum(left, rr), right) - res, 0.0)
