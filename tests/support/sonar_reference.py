"""The per-reading sonar model and filter as they were before batching: a reference for tests.

A straightforward transcription of Elfes' inverse model (one reading at a time: its window, its
cone's cells, its evidence, added and clamped before the next reading) and of the sonar filter's
per-reading laser lookup. ``occfuse.core.sensors.sonar`` and ``sonar_filter`` do the same for all
readings of a call at once; tests and ``bench/build_grid.py`` compare the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from occfuse.core.grid import GridSpec
from occfuse.core.mapping import LogOddsMap, logit
from occfuse.core.sensors.laser import ABSURD_RANGE_M, ReadingStats
from occfuse.core.sensors.sonar import SonarModel, classify_ranges, sane_geometry
from occfuse.core.sensors.sonar_filter import (
    FREE_ONLY,
    KEEP,
    REMOVE,
    UNVERIFIED,
    SonarFilter,
)

__all__ = ["FREE_ONLY", "KEEP", "REMOVE", "UNVERIFIED", "classify_reading", "integrate_readings"]


def integrate_readings(
    grid: LogOddsMap,
    poses: np.ndarray,
    ranges: np.ndarray,
    fov: np.ndarray,
    min_range: np.ndarray,
    max_range: np.ndarray,
    model: SonarModel,
    mark: np.ndarray | None = None,
    surfaces: bool = False,
) -> ReadingStats:
    """Update ``grid`` with sonar readings.

    ``poses`` (k, 3) sensor poses (x, y, θ) in the world; ``ranges``, ``fov`` (rad),
    ``min_range``, ``max_range`` (k,). ``mark`` (k,) bool: False integrates a reading's free
    cone only (used by the sonar filter for readings that the laser already maps).
    ``surfaces``: ``grid`` holds a precise sensor's surfaces too, which the free cones respect
    when ``model.surface_aware`` (see the module's docstring).
    """
    r = np.asarray(ranges, np.float64)
    echo, maxr = classify_ranges(
        r, np.asarray(min_range), np.asarray(max_range), model.max_range_margin
    )
    width = (
        np.full(r.shape, math.radians(model.beam_width_deg))
        if model.beam_width_deg is not None
        else np.asarray(fov, np.float64)
    )
    sane = sane_geometry(poses, width)
    echo &= sane
    maxr &= sane
    stats = ReadingStats(int(echo.sum()), int(maxr.sum()), int((~echo & ~maxr).sum()))
    clear = maxr if model.max_range_policy == "clear" else np.zeros_like(maxr)
    if mark is None:
        mark = np.ones(r.shape, bool)
    lf, lo = logit(model.p_free) * model.weight, logit(model.p_occ) * model.weight
    for k in np.flatnonzero(echo | clear):
        top = float(max_range[k])
        rk = r[k] if echo[k] else (min(model.clear_range, top) if top > 0 else model.clear_range)
        _cone(
            grid,
            poses[k],
            rk,
            float(width[k]),
            float(min_range[k]),
            model,
            lf,
            lo if (echo[k] and mark[k]) else 0.0,
            surfaces and model.surface_aware,
        )
    return stats


@dataclass(frozen=True, eq=False)
class Cone:
    """The cells of a window around one reading's cone.

    ``r0``, ``c0``: grid cell of the window's (0, 0); ``inside`` (h, w) bool: cells whose centre
    lies in the cone between ``r_min`` and ``reach``; ``d`` and ``phi``: distance (m) and bearing
    off the axis (rad) of the inside cells, in ``inside``'s flat order.
    """

    r0: int
    c0: int
    inside: np.ndarray
    d: np.ndarray
    phi: np.ndarray


def cone_cells(
    spec: GridSpec, pose: np.ndarray, reach: float, width: float, r_min: float
) -> Cone | None:
    """The cells of ``spec`` inside a cone of ``width`` (rad) out to ``reach`` from ``pose``."""
    half = width / 2.0
    px, py, yaw = float(pose[0]), float(pose[1]), float(pose[2])
    if (
        not all(math.isfinite(v) for v in (px, py, yaw))
        or not 0 < width < math.pi
        or not 0 < reach <= 2 * ABSURD_RANGE_M
    ):
        return None  # no cone to draw: a max-range reading of a sensor whose max_range is inf...
    # the window: the apex and seven points along the arc (as window_of, in plain floats: this
    # runs once per reading, on a handful of numbers)
    res, (ox, oy) = spec.resolution_m, spec.origin_m
    xs, ys = [px], [py]
    for i in range(7):
        a = yaw - half + i * (width / 6.0)
        xs.append(px + reach * math.cos(a))
        ys.append(py + reach * math.sin(a))
    rows, cols = spec.shape
    c0 = max(math.floor((min(xs) - ox) / res) - 1, 0)
    r0 = max(math.floor((min(ys) - oy) / res) - 1, 0)
    c1 = min(math.floor((max(xs) - ox) / res) + 1, cols - 1)
    r1 = min(math.floor((max(ys) - oy) / res) + 1, rows - 1)
    if c1 < c0 or r1 < r0:
        return None
    dx = (ox + (c0 + np.arange(c1 - c0 + 1) + 0.5) * res - px)[None, :]
    dy = (oy + (r0 + np.arange(r1 - r0 + 1) + 0.5) * res - py)[:, None]
    c, s = math.cos(yaw), math.sin(yaw)
    along = dx * c + dy * s
    across = dy * c - dx * s
    d = np.sqrt(dx * dx + dy * dy)  # the distance does not depend on the rotation
    inside = (along > d * math.cos(half)) & (d <= reach) & (d >= r_min)
    idx = np.flatnonzero(inside)
    if idx.size == 0:
        return None
    return Cone(r0, c0, inside, d.ravel()[idx], np.arctan2(across.ravel()[idx], along.ravel()[idx]))


def _cone(
    grid: LogOddsMap,
    pose: np.ndarray,
    r: float,
    width: float,
    r_min: float,
    model: SonarModel,
    lf: float,
    lo: float,
    surfaces: bool = False,
) -> None:
    """Add one reading's evidence (Elfes' model) on the window around its cone."""
    eps = max(model.range_noise_abs, model.range_noise_rel * r)
    cone = cone_cells(grid.spec, pose, r + eps, width, r_min)
    if cone is None:
        return
    di = cone.d
    e_a = 1.0 - (cone.phi / (width / 2.0)) ** 2
    empty_end = r - eps
    empty = di < empty_end
    if empty_end > r_min:
        free = lf * (1.0 - ((di - r_min) / (empty_end - r_min)) ** 2)
    else:  # no cell lies nearer than R - eps and at least R_min
        free = np.zeros_like(di)
    if surfaces:  # a sonar misses surfaces (specular, multipath): see _map_occupancy
        free = free * np.minimum(1.0, 2.0 * (1.0 - _map_occupancy(grid, cone)))
    if lo != 0.0:
        occupied = lo * np.maximum(1.0 - ((di - r) / eps) ** 2, 0.0)  # (never above 1)
        val = np.where(empty, free, occupied)
    else:
        val = np.where(empty, free, 0.0)
    val *= e_a
    delta = np.zeros(cone.inside.shape, np.float32)
    delta[cone.inside] = val
    grid.add(cone.r0, cone.c0, delta)


def _map_occupancy(grid: LogOddsMap, cone: Cone) -> np.ndarray:
    """The occupancy probability the map holds so far in each cell of ``cone`` (0.5 unknown).

    A sonar hears a smooth surface only near normal incidence: seen obliquely, the wall beside
    a door reflects the pulse away, and the echo comes from farther (multipath) or not at all.
    So a reading whose free cone crosses a surface that the map already holds (the laser's wall
    in one grid) says nothing against that surface: its free evidence there fades with the
    map's occupancy, ``min(1, 2·(1 - P))`` (full on unknown and free cells, none on certain
    surfaces).
    """
    h, w = cone.inside.shape
    rows, cols = grid.spec.shape
    win = np.zeros((h, w), np.float32)
    rb, cb = min(cone.r0 + h, rows), min(cone.c0 + w, cols)
    win[: rb - cone.r0, : cb - cone.c0] = grid.logodds[cone.r0 : rb, cone.c0 : cb]
    return 1.0 / (1.0 + np.exp(-win[cone.inside].astype(np.float64)))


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
    the beam width (rad).
    """
    look = max_range if is_max else r
    tau = max(params.tau_abs, params.tau_rel * look)
    cone = cone_cells(spec, pose, look + tau, width, r_min)
    if cone is None:
        return UNVERIFIED
    window = laser_logodds[
        cone.r0 : cone.r0 + cone.inside.shape[0], cone.c0 : cone.c0 + cone.inside.shape[1]
    ]
    p = window[cone.inside]
    surface = p > logit(params.occupied)
    r_laser = float(cone.d[surface].min()) if surface.any() else math.inf
    if is_max:
        return REMOVE if math.isfinite(r_laser) else UNVERIFIED
    if r > r_laser + tau:
        return REMOVE
    if abs(r - r_laser) <= tau:
        return FREE_ONLY
    near = cone.d < r - tau
    seen = float((p[near] != 0.0).mean()) if near.any() else 1.0
    return KEEP if seen >= params.min_seen else UNVERIFIED
