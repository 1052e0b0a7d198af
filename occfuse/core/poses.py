"""Robot poses over time: interpolation at reading stamps, with gaps refused.

A reading is placed with the robot pose at its own stamp, interpolated between the two nearest
poses (linear in x, y; shortest arc in yaw). A stamp farther than ``max_gap_ns`` from every pose
is refused (the pose there is unknown), which is how a pose dropout is kept from smearing a map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from occfuse.errors import PoseLookupError

DEFAULT_MAX_GAP_NS = 200_000_000  # 0.2 s, docs/ARCHITECTURE.md


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True, eq=False)
class PoseTrack:
    """Planar poses sorted by time.

    Attributes
    ----------
    stamps_ns
        int64, shape (n,), strictly increasing.
    xy
        float64, shape (n, 2), metres in ``map``.
    yaw
        float64, shape (n,), radians.
    """

    stamps_ns: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray

    @classmethod
    def from_arrays(
        cls, stamps_ns: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray
    ) -> PoseTrack:
        """Build a track, sorting by stamp and keeping the last of duplicate stamps."""
        t = np.asarray(stamps_ns, dtype=np.int64)
        order = np.argsort(t, kind="stable")
        t = t[order]
        keep = np.append(t[1:] != t[:-1], True) if t.size else np.zeros(0, bool)
        xy = np.column_stack([np.asarray(x, float), np.asarray(y, float)])[order][keep]
        yaw_s = np.asarray(yaw, float)[order][keep]
        if not (np.isfinite(xy).all() and np.isfinite(yaw_s).all()):
            raise PoseLookupError("poses contain NaN or inf")
        return cls(t[keep], xy, yaw_s)

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    def lookup(
        self, stamps_ns: np.ndarray, max_gap_ns: int = DEFAULT_MAX_GAP_NS
    ) -> tuple[np.ndarray, np.ndarray]:
        """Poses at ``stamps_ns``.

        Returns
        -------
        poses
            float64, shape (m, 3): x, y, yaw; rows where ``valid`` is false are NaN.
        valid
            bool, shape (m,): a pose lies within ``max_gap_ns`` of the stamp.
        """
        q = np.atleast_1d(np.asarray(stamps_ns, dtype=np.int64))
        out = np.full((q.shape[0], 3), np.nan)
        n = len(self)
        if n == 0:
            return out, np.zeros(q.shape[0], bool)
        hi = np.clip(np.searchsorted(self.stamps_ns, q, side="left"), 0, n - 1)
        lo = np.clip(hi - 1, 0, n - 1)
        t_lo, t_hi = self.stamps_ns[lo], self.stamps_ns[hi]
        nearest = np.minimum(np.abs(q - t_lo), np.abs(t_hi - q))
        valid = nearest <= max_gap_ns
        span = (t_hi - t_lo).astype(np.float64)
        w = np.where(span > 0, (q - t_lo) / np.where(span > 0, span, 1.0), 0.0)
        w = np.clip(w, 0.0, 1.0)[:, None]
        xy = self.xy[lo] * (1.0 - w) + self.xy[hi] * w
        dyaw = wrap_angle(self.yaw[hi] - self.yaw[lo])
        yaw = wrap_angle(self.yaw[lo] + w[:, 0] * dyaw)
        out[valid, :2] = xy[valid]
        out[valid, 2] = yaw[valid]
        return out, valid

    def pose_at(
        self, stamp_ns: int, max_gap_ns: int = DEFAULT_MAX_GAP_NS
    ) -> tuple[float, float, float] | None:
        """The pose at one stamp as plain floats, ``None`` in a gap: :meth:`lookup` for one stamp
        (the same arithmetic, without the array overhead that dominates for a single query)."""
        n = len(self)
        if n == 0:
            return None
        hi = min(int(np.searchsorted(self.stamps_ns, stamp_ns, side="left")), n - 1)
        lo = max(hi - 1, 0)
        t_lo, t_hi = int(self.stamps_ns[lo]), int(self.stamps_ns[hi])
        if min(abs(stamp_ns - t_lo), abs(t_hi - stamp_ns)) > max_gap_ns:
            return None
        span = float(t_hi - t_lo)
        w = min(max(float(stamp_ns - t_lo) / span, 0.0), 1.0) if span > 0 else 0.0
        x0, y0 = float(self.xy[lo, 0]), float(self.xy[lo, 1])
        x1, y1 = float(self.xy[hi, 0]), float(self.xy[hi, 1])
        yaw0, yaw1 = float(self.yaw[lo]), float(self.yaw[hi])
        dyaw = (yaw1 - yaw0 + math.pi) % (2.0 * math.pi) - math.pi
        yaw = (yaw0 + w * dyaw + math.pi) % (2.0 * math.pi) - math.pi
        return x0 * (1.0 - w) + x1 * w, y0 * (1.0 - w) + y1 * w, yaw

    def at(self, stamp_ns: int, max_gap_ns: int = DEFAULT_MAX_GAP_NS) -> np.ndarray:
        """The pose (x, y, yaw) at one stamp.

        Raises
        ------
        PoseLookupError
            No pose lies within ``max_gap_ns`` of the stamp.
        """
        poses, valid = self.lookup(np.array([stamp_ns]), max_gap_ns)
        if not valid[0]:
            raise PoseLookupError(
                f"no pose within {max_gap_ns / 1e9:g} s of stamp {stamp_ns} ns",
                hint="check the pose topic, or raise the allowed pose gap",
            )
        return poses[0]


@dataclass(frozen=True, eq=False)
class ConstantTrack:
    """One pose at every time: a stationary sensor (``--pose-source static``).

    Has :class:`PoseTrack`'s lookup interface; every stamp has the pose.
    """

    x: float
    y: float
    yaw: float

    @property
    def stamps_ns(self) -> np.ndarray:
        return np.zeros(1, np.int64)

    @property
    def xy(self) -> np.ndarray:
        return np.array([[self.x, self.y]])

    def __len__(self) -> int:
        return 1

    def lookup(
        self, stamps_ns: np.ndarray, max_gap_ns: int = DEFAULT_MAX_GAP_NS
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pose for every stamp (all valid)."""
        q = np.atleast_1d(np.asarray(stamps_ns, dtype=np.int64))
        return np.tile([self.x, self.y, self.yaw], (q.shape[0], 1)), np.ones(q.shape[0], bool)

    def pose_at(
        self, stamp_ns: int, max_gap_ns: int = DEFAULT_MAX_GAP_NS
    ) -> tuple[float, float, float] | None:
        """The pose."""
        return (self.x, self.y, self.yaw)
