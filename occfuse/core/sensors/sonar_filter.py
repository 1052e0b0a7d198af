"""Sonar filtration by laser: drop the sonar readings the laser contradicts, keep the ones it
cannot see.

The paper uses such a filter ("one grid and filtration", its ref. [8]) without giving it. This
one compares each sonar reading with the laser map built so far (the laser's own log-odds grid,
which includes the latest scan). In the reading's cone, ``r_L`` is the distance to the nearest
cell the laser holds occupied (``P > occupied``) and ``seen`` the share of the cone's cells
nearer than the sonar range that the laser has observed at all. With the tolerance
``τ = max(tau_abs, tau_rel·r)``:

=============================================  ==========  =====================================
case                                           decision    why
=============================================  ==========  =====================================
``r_s > r_L + τ``                              remove      the laser sees a nearer surface that
                                                           the sonar missed (specular reflection,
                                                           or an echo from beside a doorway the
                                                           laser sees through)
max-range reading, laser surface in the cone   remove      specular dropout
``|r_s - r_L| <= τ``                           free only   the laser maps that surface already:
                                                           keep the free cone, do not mark the
                                                           arc again (no double counting; the arc
                                                           of a wide beam is what closes doors)
``r_s < r_L - τ`` (or no laser surface) and    keep        an obstacle outside the laser's
the laser has seen the space (``seen >=``                  plane (a low box) or glass
``min_seen``)
the laser has not seen the cone                unverified  kept as it is, counted
=============================================  ==========  =====================================

Crosstalk (a spurious short reading) looks like a low obstacle to this test; it is left to the
Bayes update, where later readings outvote it.

:func:`classify_readings` decides all readings of a ring in one lookup of the laser map (the
cones' cells of all readings at once, then per-reading minima and counts); a reading sees only
the laser map, so its decision is the same as alone (:func:`classify_reading`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from occfuse.core.grid import GridSpec
from occfuse.core.mapping import logit
from occfuse.core.sensors.sonar import cone_cells

KEEP, FREE_ONLY, REMOVE, UNVERIFIED = 0, 1, 2, 3
DECISIONS = {KEEP: "kept", FREE_ONLY: "free_only", REMOVE: "removed", UNVERIFIED: "unverified"}


@dataclass(frozen=True)
class SonarFilter:
    """Thresholds of the sonar filtration."""

    tau_abs: float = 0.15  # m
    tau_rel: float = 0.05  # fraction of the sonar range
    occupied: float = 0.65  # laser map probability that counts as a surface
    min_seen: float = 0.5  # share of the cone the laser must have observed

    def __post_init__(self) -> None:
        if self.tau_abs <= 0 or self.tau_rel < 0 or not 0.5 < self.occupied < 1:
            raise ValueError("filter needs tau_abs > 0, tau_rel >= 0, 0.5 < occupied < 1")
        if not 0 <= self.min_seen <= 1:
            raise ValueError("filter min_seen must lie in [0, 1]")


def classify_reading(
    laser_logodds: np.ndarray,
    spec: GridSpec,
    pose: np.ndarray,
    r: float,
    width: float,
    r_min: float,
    max_range: float,
    is_max: bool,
    params: SonarFilter,
) -> int:
    """The decision (KEEP, FREE_ONLY, REMOVE, UNVERIFIED) for one sonar reading.

    ``laser_logodds`` is the laser map's log-odds array on ``spec`` (0 where unobserved);
    ``pose`` the transducer's (x, y, θ); ``r`` the range (ignored when ``is_max``); ``width``
    the beam width (rad). One reading of :func:`classify_readings`.
    """
    one = classify_readings(
        laser_logodds,
        spec,
        np.asarray(pose, np.float64).reshape(1, 3),
        np.array([r], np.float64),
        np.array([width], np.float64),
        np.array([r_min], np.float64),
        np.array([max_range], np.float64),
        np.array([is_max], bool),
        params,
    )
    return int(one[0])


def classify_readings(
    laser_logodds: np.ndarray,
    spec: GridSpec,
    poses: np.ndarray,
    r: np.ndarray,
    width: np.ndarray,
    r_min: np.ndarray,
    max_range: np.ndarray,
    is_max: np.ndarray,
    params: SonarFilter,
) -> np.ndarray:
    """The decisions (k,) int8 of k sonar readings, all cones looked up at once.

    ``poses`` (k, 3) the transducers' (x, y, θ); ``r``, ``width`` (rad), ``r_min``,
    ``max_range``, ``is_max`` (k,), as for :func:`classify_reading`. The readings are
    independent of each other (each sees only the laser map).
    """
    r = np.asarray(r, np.float64).reshape(-1)
    is_max = np.asarray(is_max, bool).reshape(-1)
    k = r.size
    with np.errstate(invalid="ignore", over="ignore"):
        look = np.where(is_max, np.asarray(max_range, np.float64).reshape(-1), r)
        rel = params.tau_rel * look
        tau = np.where(rel > params.tau_abs, rel, params.tau_abs)  # (as max(a, b): NaN -> a)
        reach = look + tau
        short = np.where(is_max, np.nan, r - tau)  # the near part: d < r - tau
    poses = np.asarray(poses, np.float64).reshape(-1, 3)
    width = np.asarray(width, np.float64).reshape(-1)
    r_min = np.asarray(r_min, np.float64).reshape(-1)
    # the laser's surfaces in each cone: only cells above the threshold are tested
    surface = (laser_logodds, logit(params.occupied))
    surf = cone_cells(spec, poses, reach, width, r_min, bearing=False, above=surface)
    n_surf = np.bincount(surf.owner, minlength=k)
    r_laser = np.full(k, math.inf)
    if surf.owner.size:
        hit = n_surf > 0
        r_laser[hit] = np.minimum.reduceat(surf.d, (np.cumsum(n_surf) - n_surf)[hit])
    # the near part of each echo's cone (in the same window), and how much of it the laser saw
    near = cone_cells(spec, poses, short, width, r_min, bearing=False, window_reach=reach)
    close = near.d < short[near.owner]
    seen_p = laser_logodds.reshape(-1)[near.flat] != 0.0
    n_near = np.bincount(near.owner[close], minlength=k)
    n_seen = np.bincount(near.owner[close & seen_p], minlength=k)
    drawn = (n_surf > 0) | (np.bincount(near.owner, minlength=k) > 0)
    rest = np.flatnonzero(~drawn)  # has the cone any cell at all? (rarely asked)
    if rest.size:
        other = cone_cells(spec, poses[rest], reach[rest], width[rest], r_min[rest], False)
        drawn[rest[np.unique(other.owner)]] = True
    with np.errstate(invalid="ignore", over="ignore"):
        seen = np.where(n_near > 0, n_seen / np.maximum(n_near, 1), 1.0)
        decision = np.where(seen >= params.min_seen, KEEP, UNVERIFIED)
        decision = np.where(np.abs(r - r_laser) <= tau, FREE_ONLY, decision)
        decision = np.where(r > r_laser + tau, REMOVE, decision)
    decision = np.where(is_max, np.where(np.isfinite(r_laser), REMOVE, UNVERIFIED), decision)
    return np.where(drawn, decision, UNVERIFIED).astype(np.int8)
