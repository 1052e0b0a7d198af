"""The robot's own footprint as evidence: where the robot was, there was no obstacle.

A robot that drove along a trajectory was physically there, so every cell under its disc along
the way was free at that time, whatever the range sensors made of it (a sonar arc smeared over
the trajectory, a camera that took a shadow for an obstacle). Nav2's costmap clears the
footprint in the same way. :func:`footprint_window` rasterises the swept disc on the window
around the trajectory (:func:`footprint_mask`: the same on the whole grid); :func:`clear_footprint`
sets those cells of a :class:`~occfuse.core.mapping.LogOddsMap` to its free clamp.

The trajectory is densified so that consecutive samples lie at most half a cell apart; a cell
is under the footprint when its centre lies within ``radius`` of a sample. Everything is
vectorised over samples and window offsets, in chunks of a bounded number of (sample, offset)
pairs, so memory stays bounded on long logs and fine grids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from occfuse.core.grid import GridSpec
from occfuse.core.mapping import LogOddsMap
from occfuse.core.polyline import densify

_CELLS = 1 << 16  # (sample, offset) pairs per vectorised step: a few MB of temporaries


@dataclass(frozen=True)
class FootprintParams:
    """The robot's footprint: a disc of ``radius`` (m); ``enabled`` switches the evidence off."""

    radius: float = 0.2
    enabled: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError("footprint radius must be a positive number of metres")


def footprint_mask(
    spec: GridSpec, xy: np.ndarray, radius: float, max_jump: float = 1.0
) -> np.ndarray:
    """Cells of ``spec`` whose centre lies within ``radius`` of the trajectory ``xy`` (n, 2).

    Consecutive poses farther apart than ``max_jump`` (m: a localisation jump, a gap in the
    log) are not joined: only the poses themselves clear their discs there. The whole grid's
    mask; :func:`footprint_window` gives the same cells in the trajectory's window only.
    """
    mask = np.zeros(spec.shape, bool)
    r0, c0, window = footprint_window(spec, xy, radius, max_jump)
    mask[r0 : r0 + window.shape[0], c0 : c0 + window.shape[1]] = window
    return mask


def footprint_window(
    spec: GridSpec, xy: np.ndarray, radius: float, max_jump: float = 1.0
) -> tuple[int, int, np.ndarray]:
    """:func:`footprint_mask` on the window of the grid around the trajectory only.

    Returns ``(r0, c0, window)``: ``window`` (bool) holds the cells from grid cell ``(r0, c0)``
    on (empty when no pose is finite or the trajectory lies off the grid). The grid spans the
    trajectory plus the sensors' range, so the window is a small part of it.
    """
    res = spec.resolution_m
    rows, cols = spec.shape
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    xy = xy[np.isfinite(xy).all(axis=1)]
    if xy.shape[0] == 0:
        return 0, 0, np.zeros((0, 0), bool)
    # split at jumps, densify each piece
    if xy.shape[0] > 1:
        jumps = np.flatnonzero(np.hypot(*np.diff(xy, axis=0).T) > max_jump) + 1
        pieces = np.split(xy, jumps)
    else:
        pieces = [xy]
    pts = np.vstack([densify(p, res / 2.0) for p in pieces])
    ox, oy = spec.origin_m
    k = math.ceil(radius / res) + 1
    with np.errstate(invalid="ignore", over="ignore"):
        lo = np.floor((pts.min(axis=0) - (ox, oy)) / res) - k
        hi = np.floor((pts.max(axis=0) - (ox, oy)) / res) + k
    wc0, wr0 = (int(v) for v in np.clip(lo, 0, (cols, rows)))
    wc1, wr1 = (int(v) for v in np.clip(hi + 1, 0, (cols, rows)))
    window = np.zeros((max(wr1 - wr0, 0), max(wc1 - wc0, 0)), bool)
    if window.size == 0:
        return 0, 0, np.zeros((0, 0), bool)
    off = np.arange(-k, k + 1)
    dr, dc = (a.ravel() for a in np.meshgrid(off, off, indexing="ij"))
    chunk = max(1, _CELLS // dr.size)  # samples a step: bounded memory whatever the resolution
    for i in range(0, pts.shape[0], chunk):
        p = pts[i : i + chunk]
        c0 = np.floor((p[:, 0] - ox) / res).astype(np.int64)
        r0 = np.floor((p[:, 1] - oy) / res).astype(np.int64)
        rr = r0[:, None] + dr[None, :]
        cc = c0[:, None] + dc[None, :]
        cx = ox + (cc + 0.5) * res - p[:, 0:1]
        cy = oy + (rr + 0.5) * res - p[:, 1:2]
        hit = (cx * cx + cy * cy <= radius * radius) & (rr >= wr0) & (rr < wr1)
        hit &= (cc >= wc0) & (cc < wc1)
        window[rr[hit] - wr0, cc[hit] - wc0] = True
    return wr0, wc0, window


def clear_footprint(grid: LogOddsMap, mask: np.ndarray, r0: int = 0, c0: int = 0) -> int:
    """Set the cells of ``mask`` to the map's free clamp; returns how many cells it cleared.

    ``mask`` covers the grid from cell ``(r0, c0)`` on (the whole grid by default; a window of
    :func:`footprint_window` with its offset). The robot's presence is the strongest free
    evidence a log holds, so it overrides what the range sensors said (as far as the clamp
    allows: the cell stays changeable).
    """
    lo = np.float32(np.log(grid.clamp_min / (1.0 - grid.clamp_min)))
    view = grid.logodds[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]]
    view[mask[: view.shape[0], : view.shape[1]]] = lo
    return int(mask.sum())
