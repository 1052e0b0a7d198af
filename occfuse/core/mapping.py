"""Occupancy mapping in log-odds: the Bayes update of eq. 8 with clamping.

With ``l = log(P / (1 - P))`` the paper's Bayes update of a cell by a reading (eq. 8-10) is the
sum ``l(c | R) = l(c) + log(p(R|c) / (1 - p(R|c)))`` from the unknown prior ``P = 0.5``. Sums are
clamped to ``[l_min, l_max]`` (as OctoMap does), so no reading, however certain, makes a cell
absorbing: later evidence can always change it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from occfuse.core.grid import Grid, GridSpec


def logit(p: float) -> float:
    """``log(p / (1 - p))``."""
    return float(np.log(p / (1.0 - p)))


@dataclass
class LogOddsMap:
    """A grid of log-odds being built; ``spec`` fixes its cells.

    ``clamp_min`` / ``clamp_max`` are the probabilities the cells are held between (defaults:
    0.02 and 0.98, |l| <= 3.89).
    """

    spec: GridSpec
    clamp_min: float = 0.02
    clamp_max: float = 0.98
    logodds: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.logodds = np.zeros(self.spec.shape, np.float32)
        self._lo, self._hi = logit(self.clamp_min), logit(self.clamp_max)

    def add(self, r0: int, c0: int, delta: np.ndarray) -> None:
        """Add ``delta`` (a window whose cell (0, 0) is grid cell (r0, c0)) and clamp.

        Parts of the window outside the grid are dropped.
        """
        cut = self._cut(r0, c0, delta.shape)
        if cut is None:
            return
        view, (ra, rb, ca, cb) = cut
        part = np.ascontiguousarray(delta[ra:rb, ca:cb], np.float32)
        cv2.add(view, part, dst=view)
        cv2.min(view, self._hi, dst=view)
        cv2.max(view, self._lo, dst=view)

    def add_scan(
        self,
        r0: int,
        c0: int,
        free: np.ndarray,
        l_free: float,
        hit_rows: np.ndarray,
        hit_cols: np.ndarray,
        l_hit: float,
    ) -> None:
        """One reading's evidence, each cell updated at most once: a hit wins over free.

        ``free`` (uint8, 1 where freed) is a window whose cell (0, 0) is grid cell (r0, c0);
        ``hit_rows`` / ``hit_cols`` index the same window (duplicates allowed). ``l_free`` < 0
        lowers the free cells, ``l_hit`` > 0 raises the hit cells; both clamp. Parts of the window
        outside the grid are dropped.
        """
        cut = self._cut(r0, c0, free.shape)
        if cut is None:
            return
        view, (ra, rb, ca, cb) = cut
        free[hit_rows, hit_cols] = 0
        cv2.addWeighted(view, 1.0, free[ra:rb, ca:cb], l_free, 0.0, dst=view, dtype=cv2.CV_32F)
        cv2.max(view, self._lo, dst=view)
        keep = (hit_rows >= ra) & (hit_rows < rb) & (hit_cols >= ca) & (hit_cols < cb)
        hr, hc = hit_rows[keep] - ra, hit_cols[keep] - ca
        view[hr, hc] = np.minimum(view[hr, hc] + np.float32(l_hit), np.float32(self._hi))

    def _cut(
        self, r0: int, c0: int, shape: tuple[int, ...]
    ) -> tuple[np.ndarray, tuple[int, int, int, int]] | None:
        """The grid view under a window at (r0, c0) and the window's rows/cols inside the grid."""
        rows, cols = self.spec.shape
        if self.logodds.shape != (rows, cols):
            raise RuntimeError("LogOddsMap: the map was spent by to_grid")
        h, w = shape
        ra, ca = max(r0, 0), max(c0, 0)
        rb, cb = min(r0 + h, rows), min(c0 + w, cols)
        if ra >= rb or ca >= cb:
            return None
        return self.logodds[ra:rb, ca:cb], (ra - r0, rb - r0, ca - c0, cb - c0)

    def probability(self) -> np.ndarray:
        """Occupancy probabilities, float32; exactly 0.5 where nothing was observed.

        ``1 / (1 + exp(-l))`` computed in float32 (a 1 cm grid of a building has tens of
        millions of cells), by blocks of rows so that no temporary is grid-sized. ``exp``
        overflows to inf only for a clamp below about 1e-38, where P is 0 in float32 anyway,
        and 1 / (1 + inf) gives just that.
        """
        return _probability(self.logodds, np.empty_like(self.logodds))

    def to_grid(self, meta: dict | None = None, frame_id: str = "map") -> Grid:
        """The map as a :class:`~occfuse.core.grid.Grid` of probabilities; spends the map.

        The log-odds are turned into probabilities in place (the grid takes over the array), so
        a map's conversion needs no second grid-sized array; the map is empty afterwards (its
        ``logodds`` has no cells), and a later ``add`` raises a ``RuntimeError``.
        """
        p = _probability(self.logodds, self.logodds)
        self.logodds = np.zeros((0, 0), np.float32)
        return Grid(p, self.spec, frame_id, dict(meta or {}))


_BLOCK_CELLS = 1 << 16  # cells of one block of the probability conversion


def _probability(logodds: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``1 / (1 + exp(-l))`` in float32 into ``out`` (which may be ``logodds``), 0.5 where 0."""
    assert logodds.flags.c_contiguous and out.flags.c_contiguous
    flat_l, flat_p = logodds.reshape(-1), out.reshape(-1)
    for a in range(0, flat_l.size, _BLOCK_CELLS):
        lo, p = flat_l[a : a + _BLOCK_CELLS], flat_p[a : a + _BLOCK_CELLS]
        unseen = lo == 0.0
        np.negative(lo, out=p)
        with np.errstate(over="ignore"):
            np.exp(p, out=p)
        p += np.float32(1.0)
        np.reciprocal(p, out=p)
        p[unseen] = 0.5
    return out


def window_of(
    spec: GridSpec, xs: np.ndarray, ys: np.ndarray, pad: int = 1
) -> tuple[int, int, int, int]:
    """The cell window (r0, c0, rows, cols) covering world points, padded, clipped to the grid.

    ``rows`` or ``cols`` is 0 when the points lie wholly outside the grid.
    """
    r, c = spec.world_to_cell(np.asarray(xs, float), np.asarray(ys, float))
    r0 = max(int(r.min()) - pad, 0)
    c0 = max(int(c.min()) - pad, 0)
    r1 = min(int(r.max()) + pad, spec.shape[0] - 1)
    c1 = min(int(c.max()) + pad, spec.shape[1] - 1)
    return r0, c0, max(r1 - r0 + 1, 0), max(c1 - c0 + 1, 0)
