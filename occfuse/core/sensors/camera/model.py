"""The camera's range model (eq. 16-17): camera ranges into a log-odds grid.

Depth accuracy (eq. 16): a ``±pixels`` (2) row error at ``v'`` moves the floor point by
``ξ = y(v') - y(v' + 2)``; with eq. 5, ``y = -Y / (v' - Δv) + ycam``, it grows about as the
square of the distance. :func:`fit_xi` fits ``ξ(d) = c0 + c1 d + c2 d²`` (the paper's quadratic)
to the exact values over the view.

Range model (eq. 17), ``d`` a cell's distance from the camera's foot along the beam, ``r`` the
detected range, ``ξ' = max(ξ(r), cell)``:

- free: ``p = max(p_free_min, d / (2 (r - ξ')))`` for ``d`` from the first visible cell to
  ``r - ξ'`` (the paper's rising line, floored so that one frame cannot saturate a cell);
- occupied band (the replacement of the garbled middle line, docs/PAPER-NOTES.md, eq. 17): for
  ``|d - r| <= ξ'`` the log-odds ``logit(p_occ) · (1 - |d - r| / w) · cell / ξ'``, a triangle
  peaking at ``d = r`` whose sum over the band's cells is the evidence of one hit. Behind the
  border (``d >= r``) ``w = ξ'``; in front of it ``w = max(ξ(r), cell / 2)``: the cell-size floor
  of ``ξ'`` is there so that the band covers a cell, not because the border could lie a cell
  nearer (the bird's-eye cell at ``r`` is mostly obstacle, so the border lies at or before ``r``
  only by the part of a cell that is floor). Spread a whole cell forward, the triangle put half
  a hit on the floor in front of every face on every frame, and no beam to that face frees it
  (they stop at ``r - ξ'``): faces came out a cell thick on the sides the camera saw them from;
- beyond ``r + ξ'``: no update (not seen). A beam with no border frees up to its end and marks
  nothing.

Each cell is updated once per frame, by the mean of the values of the beams that cross it (a
beam's value in a cell: its hit where it marks one, else its free evidence there). One frame is
one image: its beams are not independent readings, as a laser's are, and a cell that one
beam's stray border marks while its neighbours see floor there is floor (with "a hit wins", as
for the laser, the camera's grids held stray occupied cells that could block a goal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occfuse.core.mapping import LogOddsMap, logit, window_of
from occfuse.core.sensors.camera.geometry import FloorParams, paper_to_image


def xi_exact(y: np.ndarray, fp: FloorParams, pixels: float = 2.0) -> np.ndarray:
    """Eq. 16: ``|y(v') - y(v' ± pixels)|`` at paper-frame forward coordinates ``y`` (m)."""
    _, vp, _ = paper_to_image(np.zeros_like(np.asarray(y, float)), y, fp)
    den = vp - fp.delta_v
    near = den + np.sign(den) * pixels
    return np.abs(-fp.Y / den + fp.Y / near)


def fit_xi(
    fp: FloorParams,
    foot_forward: float,
    d_max: float = 5.0,
    pixels: float = 2.0,
) -> tuple[float, float, float]:
    """The quadratic ``ξ(d) = c0 + c1 d + c2 d²`` fitted to eq. 16 over ``d`` in (0.3, d_max] m.

    ``foot_forward`` is the paper-frame forward coordinate (y0) of the camera's foot; d is
    measured from it.
    """
    d = np.linspace(0.3, d_max, 60)
    xi = xi_exact(d + foot_forward, fp, pixels)
    c2, c1, c0 = np.polyfit(d, xi, 2)
    return float(c0), float(c1), float(c2)


@dataclass(frozen=True)
class CameraRangeModel:
    """Parameters of eq. 17 (see the module docstring); ``xi`` the quadratic's coefficients."""

    xi: tuple[float, float, float] = (0.0, 0.0, 0.01)
    p_occ: float = 0.8
    p_free_min: float = 0.3
    weight: float = 1.0

    def __post_init__(self) -> None:
        if not 0.5 < self.p_occ < 1 or not 0 < self.p_free_min < 0.5 or self.weight <= 0:
            raise ValueError("camera model needs 0.5 < p_occ < 1, 0 < p_free_min < 0.5, weight > 0")

    def xi_at(self, d: np.ndarray) -> np.ndarray:
        """``ξ(d)`` m, never negative."""
        c0, c1, c2 = self.xi
        d = np.asarray(d, float)
        return np.maximum(c0 + c1 * d + c2 * d * d, 0.0)


def beam_logodds(
    s: np.ndarray,
    start: np.ndarray,
    r: np.ndarray,
    hit: np.ndarray,
    model: CameraRangeModel,
    cell: float,
) -> np.ndarray:
    """Eq. 17 as log-odds at distances ``s`` (n, m) along beams with ``start``, ``r``, ``hit`` (n,).

    NaN where the beam gives no update (before its first visible cell, behind its border).
    """
    xi = np.where(hit, np.maximum(model.xi_at(r), cell), 0.0)[:, None]
    s = np.broadcast_to(np.asarray(s, float), (len(r), np.shape(s)[-1]))
    r_, st, h = r[:, None], start[:, None], hit[:, None]
    free_end = r_ - xi
    with np.errstate(divide="ignore", invalid="ignore"):
        p_free = np.maximum(model.p_free_min, s / (2.0 * np.maximum(free_end, 1e-6)))
        l_free = np.log(p_free / (1.0 - p_free))
        xi_safe = np.where(xi > 0, xi, 1.0)
        front = np.where(hit, np.maximum(model.xi_at(r), 0.5 * cell), 1.0)[:, None]
        width = np.where(s < r_, front, xi_safe)  # the triangle's half-width on each side
        tri = np.maximum(1.0 - np.abs(s - r_) / width, 0.0) * cell / xi_safe
    out = np.full(s.shape, np.nan)
    free = (s >= st) & (s < free_end)
    out[free] = np.minimum(l_free[free], 0.0)
    band = h & (s >= np.maximum(free_end, st)) & (s <= r_ + xi)
    out[band] = (logit(model.p_occ) * tri)[band]
    return out * model.weight


def integrate_beams(
    grid: LogOddsMap,
    foot: tuple[float, float],
    angles: np.ndarray,
    start: np.ndarray,
    ranges: np.ndarray,
    hit: np.ndarray,
    model: CameraRangeModel,
) -> int:
    """Update ``grid`` with one frame's camera ranges (eq. 17); returns the beams used.

    ``foot`` (x, y) m and ``angles`` (n,) rad are in ``map``; ``start``, ``ranges`` m from the foot.
    """
    use = np.isfinite(ranges) & np.isfinite(start) & (ranges > start)
    if not use.any():
        return 0
    a, st, r, h = angles[use], start[use], ranges[use], hit[use]
    res = grid.spec.resolution_m
    xi_max = float(np.max(np.where(h, np.maximum(model.xi_at(r), res), 0.0)))
    s = np.arange(0.0, float(r.max()) + xi_max + res, 0.5 * res)
    delta = beam_logodds(s[None, :], st, r, h, model, res)
    keep = np.isfinite(delta)
    bx = foot[0] + s[None, :] * np.cos(a)[:, None]
    by = foot[1] + s[None, :] * np.sin(a)[:, None]
    xs, ys, ds = bx[keep], by[keep], delta[keep].astype(np.float32)
    if xs.size == 0:
        return 0
    r0, c0, hgt, wid = window_of(grid.spec, xs, ys)
    if hgt == 0 or wid == 0:
        return 0
    rr, cc = grid.spec.world_to_cell(xs, ys)
    inside = (rr >= r0) & (rr < r0 + hgt) & (cc >= c0) & (cc < c0 + wid)
    flat = ((rr - r0) * wid + (cc - c0))[inside]
    beam = np.broadcast_to(np.arange(len(a))[:, None], keep.shape)[keep][inside]
    ds = ds[inside]
    # each beam's value in each cell it crosses (its hit where it marks one), then per cell the
    # mean over those beams; a beam's samples come in order along it, and a ray crosses a cell
    # once, so its samples in one cell are one run
    if flat.size == 0:  # every point lies outside the grid
        return int(use.sum())
    key = beam.astype(np.int64) * (hgt * wid) + flat
    run = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    pos = np.maximum.reduceat(np.maximum(ds, 0.0), run)
    neg = np.minimum.reduceat(np.minimum(ds, 0.0), run)
    cell = flat[run]
    total = np.bincount(cell, weights=np.where(pos > 0, pos, neg), minlength=hgt * wid)
    beams = np.bincount(cell, minlength=hgt * wid)
    grid.add(r0, c0, (total / np.maximum(beams, 1)).astype(np.float32).reshape(hgt, wid))
    return int(use.sum())
