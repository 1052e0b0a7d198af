"""Polylines in the plane: resampling (for path safety and the robot's footprint).

Kept apart from :mod:`occfuse.core.evaluation` (which needs scipy) so that a laser or sonar
build, whose footprint samples the trajectory with it, does not load scipy.
"""

from __future__ import annotations

import numpy as np


def densify(points: np.ndarray, step: float) -> np.ndarray:
    """Points along the polyline ``points`` (n, 2) at most ``step`` apart, ends included.

    Every original point is kept; segment ``i`` gets ``ceil(length / step)`` points (a length
    within rounding of a whole number of steps: that number), evenly spaced from its start (all
    segments at once, no loop).
    """
    points = np.asarray(points, np.float64).reshape(-1, 2)
    if len(points) < 2:
        return points
    seg = np.diff(points, axis=0)
    # (a length a whole number of steps, to rounding, takes that many: 0.1 / 0.05 is 2, not 3)
    n = np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step - 1e-9).astype(np.int64)
    n = np.maximum(n, 1)
    owner = np.repeat(np.arange(seg.shape[0]), n)
    first = np.cumsum(n) - n
    frac = (np.arange(int(n.sum())) - first[owner]) / n[owner]
    return np.vstack([points[owner] + frac[:, None] * seg[owner], points[-1:]])
