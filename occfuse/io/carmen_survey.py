"""The first pass over a CARMEN log: each laser's no-return value and where its poses come from.

A laser reports "no return" as one fixed reading: the SICK LMS in the Intel log 81.83 m, the
scanner of the Acapulco Convention Center log 51.15 m. Taken as hits, those readings draw phantom
walls; as ``inf`` (REP 117) the mapper counts them as max-range. The value comes, in this order,
from ``--max-range``, the log's ``PARAM ..._laser_max``, a detection on the readings, else 80 m.

**Detection.** The largest reading of a laser is its no-return value when at least
:data:`MIN_SHARE` (but not more than :data:`MAX_SHARE`) of all its readings sit exactly at it
(the same number) and it holds at least :data:`MIN_RATIO` times as many readings as any value
within :data:`NEARBY_M` below it. A log with no such peak (the readings thin out towards the
largest) detects nothing.

**Memory.** Each laser's readings are counted by value as they stream by (as text, so the pass
is cheap); a laser has a bounded number of distinct readings, so memory stays flat however
long the log is.

**Poses.** A raw (``.clf``) log's ``FLASER`` pose is the odometry (plus the laser's offset along
the heading); a corrected log's differs from it. When every ``FLASER`` pose keeps its odometry
fields' heading and a constant distance from them, those fields stay near the last ``ODOM``
line (within 1 m and 0.5 rad: a corrected log that overwrote them too is not taken for raw),
and there is no ``TRUEPOS``, the poses are odometry.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

from occfuse.errors import LogFormatError

MIN_SHARE = 0.005
"""Share of a laser's readings that must sit at its largest value for a detection."""
MAX_SHARE = 0.9
"""Above this share the value is what the laser mostly measures, not a no-return value."""
MIN_RATIO = 10.0
"""How many times more readings the value holds than any nearby value."""
NEARBY_M = 1.0
"""The values below the largest that count as nearby (m)."""
HIST_MAX_M = 1000.0
"""Readings at or above this (m) are never a no-return value."""
_POSE_TOL_M, _POSE_TOL_RAD = 0.01, 1e-4  # "the same as the odometry"
_ODOM_GAP_M, _ODOM_GAP_RAD = 1.0, 0.5  # odometry fields this close to the last ODOM line
LASERS = {"FLASER": "front", "RLASER": "rear"}
_KNOWN = {"FLASER", "RLASER", "ROBOTLASER1", "ODOM", "TRUEPOS", "PARAM"}


@dataclass(frozen=True)
class NoReturn:
    """A laser's no-return range (m), where it came from and, once the log is written, how many
    readings were written as ``inf``."""

    range_m: float
    source: str  # "--max-range", "PARAM <name>", "detected", "default"
    share: float | None = None  # detected: share of the laser's readings at the value


class _Histogram:
    """How often each reading of one laser occurs, counted on the text of the readings.

    Counting the tokens (``Counter.update``, no number parsing) keeps the first pass cheap; the
    distinct readings of a laser are bounded by its resolution (a few thousand at 1 cm), so
    memory does not grow with the log.
    """

    def __init__(self) -> None:
        self.tokens: Counter[str] = Counter()

    def add(self, tokens: list[str]) -> None:
        self.tokens.update(tokens)

    def no_return(self) -> tuple[float, int, int] | None:
        """The detected no-return value, its count and the laser's total readings, or None
        (the rule is in the module docstring)."""
        total = sum(self.tokens.values())
        values, counts = [], []
        for token, count in self.tokens.items():
            try:
                value = float(token)
            except ValueError:
                continue
            if math.isfinite(value) and 0.0 <= value < HIST_MAX_M:
                values.append(value)
                counts.append(count)
        if not values:
            return None
        v, inverse = np.unique(np.array(values), return_inverse=True)
        c = np.bincount(inverse, weights=np.array(counts, np.float64)).astype(np.int64)
        top, at = float(v[-1]), int(c[-1])
        near = (v >= top - NEARBY_M) & (v < top)
        nearby = int(c[near].max()) if near.any() else 0
        share = at / total
        if MIN_SHARE <= share <= MAX_SHARE and at >= MIN_RATIO * max(nearby, 1):
            return top, at, total
        return None


@dataclass
class Survey:
    """What the first pass learned: per laser side the histogram, the ``PARAM`` max ranges, and
    whether the ``FLASER`` poses are plain odometry."""

    hist: dict[str, _Histogram] = field(default_factory=dict)
    param_max: dict[str, tuple[float, str]] = field(default_factory=dict)
    flaser: int = 0
    truepos: int = 0
    neff: int = 0  # NEFF lines: a SLAM tool (gmapping) wrote the log, its poses are corrected
    _yaw_dev: float = 0.0
    _dist_lo: float = math.inf
    _dist_hi: float = -math.inf
    _odom: tuple[float, float, float] | None = None
    _odom_gap_m: float = 0.0
    _odom_gap_rad: float = 0.0

    @property
    def odometry_only(self) -> bool:
        """Every FLASER pose is its odometry fields' (up to a fixed offset), those fields follow
        the ODOM lines (a corrected log may have overwritten both FLASER poses), no TRUEPOS,
        and no NEFF (gmapping rewrites the poses, their odometry and the ODOM lines alike, and
        leaves its effective sample sizes)."""
        return (
            self.flaser > 0
            and self.truepos == 0
            and self.neff == 0
            and self._yaw_dev <= _POSE_TOL_RAD
            and self._dist_hi - self._dist_lo <= _POSE_TOL_M
            and self._odom_gap_m <= _ODOM_GAP_M
            and self._odom_gap_rad <= _ODOM_GAP_RAD
        )

    def odom(self, tokens: list[str]) -> None:
        pose = (float(tokens[1]), float(tokens[2]), float(tokens[3]))
        if all(math.isfinite(v) for v in pose):
            self._odom = pose

    def laser(self, tokens: list[str]) -> None:
        n = int(tokens[1])
        if n < 1 or len(tokens) != n + 11:
            return
        side = LASERS[tokens[0]]
        if side not in self.hist:
            self.hist[side] = _Histogram()
        self.hist[side].add(tokens[2 : n + 2])
        pose = [float(v) for v in tokens[n + 2 : n + 8]]
        if side == "front" and all(math.isfinite(v) for v in pose):
            lx, ly, lth, ox, oy, oth = pose
            dyaw = abs((lth - oth + math.pi) % (2.0 * math.pi) - math.pi)
            dist = math.hypot(lx - ox, ly - oy)
            self.flaser += 1
            if self._odom is not None:  # the odometry fields against the last ODOM line
                gap = math.hypot(ox - self._odom[0], oy - self._odom[1])
                turn = abs((oth - self._odom[2] + math.pi) % (2.0 * math.pi) - math.pi)
                self._odom_gap_m = max(self._odom_gap_m, gap)
                self._odom_gap_rad = max(self._odom_gap_rad, turn)
            self._yaw_dev = max(self._yaw_dev, dyaw)
            self._dist_lo, self._dist_hi = min(self._dist_lo, dist), max(self._dist_hi, dist)

    def param(self, tokens: list[str]) -> None:
        if len(tokens) < 3 or not tokens[1].endswith("laser_max"):
            return
        name = tokens[1]
        side = "front" if "front" in name else "rear" if "rear" in name else None
        value = float(tokens[2])
        if side is not None and math.isfinite(value) and value > 0:
            self.param_max[side] = (value, name)

    def no_return(self, side: str, user_max: float | None) -> NoReturn:
        """The no-return range of laser ``side``: --max-range, PARAM, detected, default."""
        if user_max is not None:
            return NoReturn(user_max, "--max-range")
        if side in self.param_max:
            value, name = self.param_max[side]
            return NoReturn(value, f"PARAM {name}")
        hist = self.hist.get(side)
        found = hist.no_return() if hist is not None else None
        if found is not None:
            return NoReturn(found[0], "detected", found[1] / found[2])
        return NoReturn(DEFAULT_MAX_RANGE, "default")


DEFAULT_MAX_RANGE = 80.0
"""The no-return range without --max-range, PARAM or a detection (SICK LMS: 81.83 m)."""


def survey(f: IO[str], path: Path, progress: Callable[[int], None] | None = None) -> Survey:
    """Read the CARMEN text ``f`` once for its lasers' readings, PARAM lines and poses.

    Raises
    ------
    LogFormatError
        The first lines hold no CARMEN message (as :func:`occfuse.io.carmen.convert`).
    """
    out = Survey()
    known = unknown = 0
    for lineno, line in enumerate(f, start=1):
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        kind = tokens[0]
        if kind == "NEFF":  # a particle filter's effective sample size: written by SLAM
            out.neff += 1
        if kind not in _KNOWN:
            unknown += 1
            if not known and unknown > 50:
                raise LogFormatError("not a CARMEN log (no known message in its first lines)", path)
            continue
        known += 1
        try:
            if kind in LASERS:
                out.laser(tokens)
            elif kind == "PARAM":
                out.param(tokens)
            elif kind == "TRUEPOS":
                out.truepos += 1
            elif kind == "ODOM":
                out.odom(tokens)
        except (ValueError, IndexError):
            continue  # the second pass counts and reports malformed lines
        if progress is not None and lineno % 5000 == 0:
            progress(lineno)
    return out
