"""The sonar's inverse model: a wide cone with angular and radial fall-off (Elfes, 1987).

A transducer at sensor pose (x, y, θ) with beam width ω reads a range R with uncertainty ε
(``max(range_noise_abs, range_noise_rel·R)``). For a cell at distance δ and bearing φ off the
axis (A. Elfes, "Sonar-based real-world mapping and navigation", IEEE J. Robotics and
Automation 3(3), 1987, after Moravec and Elfes, ICRA 1985):

    E_a(φ) = 1 - (2φ/ω)^2                                 for |φ| <= ω/2
    empty:     E_r(δ) = 1 - ((δ - R_min) / (R - ε - R_min))^2   for R_min <= δ < R - ε
    occupied:  O_r(δ) = 1 - ((δ - R) / ε)^2                     for R - ε <= δ <= R + ε

and the log-odds evidence is ``l_free·E_r·E_a`` (negative) in the empty region and
``l_occ·O_r·E_a`` on the occupied band, with ``l = log(p/(1-p))`` of the model's ``p_free`` and
``p_occ``. Cells beyond ``R + ε`` and nearer than ``R_min`` are not touched. A reading at or
beyond the maximum range (a specular dropout more often than open space) follows an explicit
policy: ``ignore`` it (default) or ``clear`` the cone to ``clear_range`` without marking
anything. Readings below ``R_min``, NaN or negative, and readings with a field of view outside
(0, π) or a non-finite pose, are skipped and counted.

With ``surface_aware`` (default) a reading's free evidence respects the surfaces a precise
sensor has put into the same grid (one grid of sonar and laser or camera). A sonar misses
surfaces: a smooth wall seen obliquely reflects the pulse away, and the echo then comes from
farther (multipath) or not at all, so the free cone of such a reading crosses the wall. Its free
evidence on a cell fades with the occupancy the grid already holds there, ``min(1, 2·(1 − P))``:
none against a surface the laser has mapped, full on unknown and free cells. In a grid of the
sonar alone the test is off: the sonar's own arcs are what its free cones must correct.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from occfuse.core.grid import GridSpec
from occfuse.core.mapping import LogOddsMap, logit
from occfuse.core.sensors.laser import ABSURD_RANGE_M, ReadingStats


@dataclass(frozen=True)
class SonarModel:
    """Parameters of the sonar model; beam width and range limits in physical units."""

    beam_width_deg: float | None = None  # None: the reading's own field_of_view
    range_noise_abs: float = 0.05  # m
    range_noise_rel: float = 0.02  # fraction of the range
    p_occ: float = 0.7
    p_free: float = 0.45  # weak: a wide cone says little about any one cell being empty
    max_range_policy: Literal["ignore", "clear"] = "ignore"
    clear_range: float = 3.0  # m, with max_range_policy "clear"
    max_range_margin: float = 0.05  # m: readings within this of max_range count as max range
    weight: float = 1.0
    surface_aware: bool = True  # in a grid with a precise sensor: no free evidence against its
    # surfaces (a smooth wall seen obliquely is one the sonar cannot hear)

    def __post_init__(self) -> None:
        if not 0.5 < self.p_occ < 1.0 or not 0.0 < self.p_free < 0.5:
            raise ValueError("sonar needs 0.5 < p_occ < 1 and 0 < p_free < 0.5")
        if self.beam_width_deg is not None and not 0 < self.beam_width_deg < 180:
            raise ValueError("sonar beam_width_deg must lie in (0, 180)")
        if self.range_noise_abs <= 0 or self.range_noise_rel < 0 or self.weight <= 0:
            raise ValueError("sonar range noise must be > 0 and weight > 0")


def classify_ranges(
    r: np.ndarray, min_range: np.ndarray, max_range: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """Masks of usable echoes and of max-range readings; the rest is invalid."""
    with np.errstate(invalid="ignore"):
        maxr = (r == np.inf) | (
            np.isfinite(r) & (r > 0) & (max_range > 0) & (r >= max_range - margin)
        )
        echo = (
            np.isfinite(r)
            & np.isfinite(min_range)
            & (r >= min_range)
            & (r > 0)
            & (r <= ABSURD_RANGE_M)
            & ~maxr
        )
        maxr &= np.isfinite(min_range)  # a corrupt min_range: the reading is invalid
    return echo, maxr


def sane_geometry(poses: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Readings whose cone can be drawn: beam width in (0, π) and a finite pose (k, 3).

    A corrupt field of view or pose makes a reading invalid, whatever its range.
    """
    w = np.asarray(width, np.float64)
    return (
        np.isfinite(w)
        & (w > 0)
        & (w < math.pi)
        & np.isfinite(np.asarray(poses, np.float64).reshape(-1, 3)).all(axis=1)
    )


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
