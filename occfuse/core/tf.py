"""A planar TF buffer: the frame tree of a log, looked up along chains of any depth, in time.

Each edge ``parent -> child`` holds the child's planar pose (x, y, yaw) in the parent, either
static (one value, good at any time) or dynamic (a time series). A lookup ``target -> source``
walks the tree from ``target`` up to the frames' common ancestor and down to ``source``,
composing (and inverting, on the way up) every edge on the way; a dynamic edge is interpolated
at each stamp (linear in x, y; the shortest arc in yaw), and a stamp before its first or after
its last transform is refused, never extrapolated.

An edge sent on ``/tf`` that never changes (older ROS 1 bags publish mountings so, again and
again) counts as static. Everything is vectorised over the stamps: no per-stamp Python loop.
"""

from __future__ import annotations

import math
import os
from array import array
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from occfuse.errors import LogFormatError
from occfuse.types import Transform

_CONSTANT = 1e-6  # m and rad: a dynamic edge whose values move less than this is static


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def compose_arrays(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a ∘ b`` for poses (n, 3) (or broadcastable (1, 3)): ``b`` expressed in ``a``'s parent."""
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    return np.stack(
        [
            a[:, 0] + c * b[:, 0] - s * b[:, 1],
            a[:, 1] + s * b[:, 0] + c * b[:, 1],
            _wrap(a[:, 2] + b[:, 2]),
        ],
        axis=1,
    )


def invert_arrays(a: np.ndarray) -> np.ndarray:
    """The inverse of poses (n, 3): ``a ∘ invert(a)`` is the identity."""
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    return np.stack(
        [-c * a[:, 0] - s * a[:, 1], s * a[:, 0] - c * a[:, 1], _wrap(-a[:, 2])], axis=1
    )


def _two_parents(
    child: str, first: str, second: str, source: str | os.PathLike[str] | None
) -> LogFormatError:
    return LogFormatError(
        f"broken TF tree: frame {child} has two parents, {first} and {second}",
        source,
        "record a TF tree in which every frame has one parent",
    )


def z_down(q: tuple[float, float, float, float]) -> bool:
    """Whether the rotation ``q`` (x, y, z, w; any length) turns the z axis below the plane:
    a planar sensor mounted upside down (roll or pitch 180 degrees) scans mirrored."""
    qx, qy, qz, qw = q
    return qw * qw + qz * qz - qx * qx - qy * qy < 0.0


@dataclass
class Edge:
    """One edge of the tree: the child's pose in the parent, static or over time."""

    parent: str
    child: str
    static: bool
    stamps_ns: np.ndarray  # int64 (n,), sorted; one entry (unused) for a static edge
    poses: np.ndarray  # float64 (n, 3)
    flipped: bool = False  # the child's z axis points down in the parent (roll or pitch 180)

    @property
    def rate_hz(self) -> float | None:
        """Messages per second over the edge's distinct stamps (None: static or one stamp)."""
        if self.static or self.stamps_ns.size < 2:
            return None
        span = float(self.stamps_ns[-1] - self.stamps_ns[0])
        return (self.stamps_ns.size - 1) / (span * 1e-9) if span > 0 else None

    def at(self, stamps_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Poses (m, 3) at ``stamps_ns`` and whether each lies inside the edge's time range."""
        q = np.asarray(stamps_ns, np.int64)
        if self.static:
            return np.broadcast_to(self.poses[:1], (q.size, 3)), np.ones(q.size, bool)
        t, p = self.stamps_ns, self.poses
        valid = (q >= t[0]) & (q <= t[-1])
        if t.size == 1:
            return np.broadcast_to(p[:1], (q.size, 3)), valid
        hi = np.clip(np.searchsorted(t, q, side="left"), 1, t.size - 1)
        lo = hi - 1
        span = (t[hi] - t[lo]).astype(np.float64)
        w = np.clip((q - t[lo]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
        xy = p[lo, :2] * (1.0 - w)[:, None] + p[hi, :2] * w[:, None]
        yaw = _wrap(p[lo, 2] + w * _wrap(p[hi, 2] - p[lo, 2]))
        return np.column_stack([xy, yaw]), valid


def _edge_one(edge: Edge, t: int) -> tuple[float, float, float] | None:
    """:meth:`Edge.at` for one stamp, in plain floats (None outside the edge's time range)."""
    if edge.static:
        p = edge.poses[0]
        return float(p[0]), float(p[1]), float(p[2])
    ts = edge.stamps_ns
    n = ts.shape[0]
    if t < ts[0] or t > ts[n - 1]:
        return None
    if n == 1:
        p = edge.poses[0]
        return float(p[0]), float(p[1]), float(p[2])
    hi = min(max(int(np.searchsorted(ts, t, side="left")), 1), n - 1)
    t0, t1 = int(ts[hi - 1]), int(ts[hi])
    w = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
    w = min(max(w, 0.0), 1.0)
    x0, y0, a0 = (float(v) for v in edge.poses[hi - 1])
    x1, y1, a1 = (float(v) for v in edge.poses[hi])
    da = (a1 - a0 + math.pi) % (2.0 * math.pi) - math.pi
    return x0 + w * (x1 - x0), y0 + w * (y1 - y0), (a0 + w * da + math.pi) % (2 * math.pi) - math.pi


@dataclass
class TfTree:
    """The frame tree of a log: edges by child frame (each frame has one parent)."""

    edges: dict[str, Edge] = field(default_factory=dict)
    _chains: dict[tuple[str, str], list[tuple[Edge, bool]]] = field(
        default_factory=dict, repr=False
    )

    @classmethod
    def from_transforms(
        cls, transforms: Iterable[Transform], source: str | os.PathLike[str] | None = None
    ) -> TfTree:
        """The tree of a log's TF messages (see :class:`TfBuilder`)."""
        builder = TfBuilder(source)
        for tr in transforms:
            builder.add(tr)
        return builder.build()

    def _add(self, edge: Edge, source: str | os.PathLike[str] | None) -> None:
        old = self.edges.get(edge.child)
        if old is not None and old.parent != edge.parent:
            raise _two_parents(edge.child, old.parent, edge.parent, source)
        self.edges[edge.child] = edge

    def _check_acyclic(self, source: str | os.PathLike[str] | None) -> None:
        for frame in self.edges:
            seen = {frame}
            f = frame
            while f in self.edges:
                f = self.edges[f].parent
                if f in seen:
                    raise LogFormatError(
                        f"broken TF tree: a cycle through frame {f}",
                        source,
                        "record a TF tree without cycles",
                    )
                seen.add(f)

    # -- what is in it -----------------------------------------------------------------------

    @property
    def frames(self) -> set[str]:
        """Every frame named in the tree."""
        return set(self.edges) | {e.parent for e in self.edges.values()}

    def ancestors(self, frame: str) -> list[str]:
        """``frame`` and its parents up to the root, in order."""
        out = [frame]
        while out[-1] in self.edges:
            out.append(self.edges[out[-1]].parent)
        return out

    def chain(self, target: str, source: str) -> list[tuple[Edge, bool]] | None:
        """The edges from ``target`` to ``source`` (each with whether it is walked inverted),
        or None when the frames are not connected."""
        up_s, up_t = self.ancestors(source), self.ancestors(target)
        common = next((f for f in up_s if f in set(up_t)), None)
        if common is None:
            return None
        inverted = [(self.edges[f], True) for f in up_t[: up_t.index(common)]]
        down = [(self.edges[f], False) for f in reversed(up_s[: up_s.index(common)])]
        return inverted + down

    def mirrored(self, target: str, source: str) -> bool:
        """Whether ``source`` hangs upside down in ``target`` (an odd number of flipped edges
        on the chain between them): a planar scan of ``source`` is then mirrored."""
        chain = self.chain(target, source) or []
        return sum(e.flipped for e, _ in chain) % 2 == 1

    def is_static(self, target: str, source: str) -> bool:
        """Whether the chain between the frames exists and holds only static edges."""
        chain = self.chain(target, source)
        return chain is not None and all(e.static for e, _ in chain)

    # -- lookups -----------------------------------------------------------------------------

    def lookup(
        self, target: str, source: str, stamps_ns: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pose of ``source`` in ``target`` at each stamp: (m, 3) and a validity mask.

        Raises
        ------
        KeyError
            The frames are not connected (the message names both).
        """
        chain = self.chain(target, source)
        if chain is None:
            raise KeyError(f"no TF chain from {target} to {source}")
        q = np.asarray(stamps_ns, np.int64).reshape(-1)
        pose = np.zeros((q.size, 3))
        valid = np.ones(q.size, bool)
        for edge, inverted in chain:
            p, ok = edge.at(q)
            pose = compose_arrays(pose, invert_arrays(p) if inverted else p)
            valid &= ok
        return pose, valid

    def lookup_one(
        self, target: str, source: str, stamp_ns: int
    ) -> tuple[float, float, float] | None:
        """:meth:`lookup` for one stamp, in plain floats (None outside the buffer): the same
        arithmetic without the array overhead that dominates for a single query."""
        key = (target, source)
        chain = self._chains.get(key)
        if chain is None:
            chain = self._chains[key] = self.chain(target, source) or []
        x, y, a = 0.0, 0.0, 0.0
        for edge, inverted in chain:
            p = _edge_one(edge, stamp_ns)
            if p is None:
                return None
            px, py, pa = p
            if inverted:
                c, s = math.cos(pa), math.sin(pa)
                px, py, pa = -c * px - s * py, s * px - c * py, -pa
            c, s = math.cos(a), math.sin(a)
            x, y, a = x + c * px - s * py, y + s * px + c * py, a + pa
        return x, y, (a + math.pi) % (2.0 * math.pi) - math.pi

    def static_pose(self, target: str, source: str) -> tuple[float, float, float] | None:
        """The fixed pose of ``source`` in ``target`` (None: not connected, or not static); a
        chain through a frame hung upside down is composed as :func:`_through_flips` says."""
        if target == source:
            return (0.0, 0.0, 0.0)
        if not self.is_static(target, source):
            return None
        chain = self.chain(target, source) or []
        if any(e.flipped for e, _ in chain):  # a frame upside down on the way
            return _through_flips(chain)
        pose, _ = self.lookup(target, source, np.zeros(1, np.int64))
        return float(pose[0, 0]), float(pose[0, 1]), float(pose[0, 2])

    def dynamic_stamps(self, target: str, source: str) -> np.ndarray:
        """The distinct stamps of the chain's dynamic edges (where a lookup has data)."""
        chain = self.chain(target, source) or []
        parts = [e.stamps_ns for e, _ in chain if not e.static]
        return np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64)


def _through_flips(chain: list[tuple[Edge, bool]]) -> tuple[float, float, float]:
    """A static chain's planar pose where some frames hang upside down: each edge is a turn by
    its yaw after, when flipped, a mirror of y (what roll or pitch 180 degrees does to the
    plane), so a frame below a flipped one turns the other way (``x, y, yaw`` of the end)."""
    x = y = yaw = 0.0
    mirror = False
    for edge, inverted in chain:
        ex, ey, eyaw = (float(v) for v in edge.poses[0])
        if inverted:  # the inverse of t, R(yaw) F: -(R F)^-1 t, and (R F)^-1 (F R F = R^-1)
            c, sn = math.cos(eyaw), math.sin(eyaw)
            if edge.flipped:  # (R F)^-1 = R F
                ex, ey = -(c * ex + sn * ey), -(sn * ex - c * ey)
            else:
                ex, ey, eyaw = -(c * ex + sn * ey), sn * ex - c * ey, -eyaw
        if mirror:
            ey, eyaw = -ey, -eyaw
        c, sn = math.cos(yaw), math.sin(yaw)
        x, y = x + c * ex - sn * ey, y + sn * ex + c * ey
        yaw = math.remainder(yaw + eyaw, math.tau)
        mirror ^= edge.flipped
    return x, y, yaw


class TfBuilder:
    """Collects a log's transforms as they stream by, into typed arrays per edge (32 bytes a
    dynamic transform, not a Transform object), then builds the :class:`TfTree`.

    Static transforms: the last sent wins. Dynamic transforms with NaN or infinite values are
    dropped (a static one is kept, so that a lookup through it can say so). A frame given two
    parents is a broken tree (:class:`LogFormatError` naming ``source``, the log).
    """

    def __init__(self, source: str | os.PathLike[str] | None = None) -> None:
        self.source = source
        self.static: dict[str, tuple[str, tuple[float, float, float]]] = {}
        self.series: dict[tuple[str, str], tuple[array[int], array[float]]] = {}
        self.flipped: dict[str, bool] = {}  # static edges whose child hangs upside down
        self.flipped_series: dict[tuple[str, str], bool] = {}  # (by a series' first transform)

    def add(self, tr: Transform) -> None:
        """Take one transform."""
        p = tr.to_2d()
        if tr.static:  # (kept even when not finite: a mount lookup names it)
            old = self.static.get(tr.child)
            if old is not None and old[0] != tr.parent:
                raise _two_parents(tr.child, old[0], tr.parent, self.source)
            self.static[tr.child] = (tr.parent, (p.x, p.y, p.yaw))
            self.flipped[tr.child] = z_down(tr.rotation)
        elif all(math.isfinite(v) for v in (*tr.translation, *tr.rotation, p.yaw)):
            key = (tr.parent, tr.child)
            rows = self.series.get(key)
            if rows is None:
                rows = self.series[key] = (array("q"), array("d"))
                self.flipped_series[key] = z_down(tr.rotation)
            rows[0].append(tr.stamp_ns)
            rows[1].extend((p.x, p.y, p.yaw))

    def build(self) -> TfTree:
        """The tree of everything taken."""
        tree = TfTree()
        for child, (parent, pose) in self.static.items():
            edge = Edge(parent, child, True, np.zeros(1, np.int64), np.array([pose]))
            edge.flipped = self.flipped.get(child, False)
            tree._add(edge, self.source)
        for (parent, child), (stamp_rows, pose_rows) in self.series.items():
            if child in self.static and self.static[child][0] == parent:
                continue  # sent on both: the static one stands
            stamps = np.frombuffer(stamp_rows, np.int64)
            order = np.argsort(stamps, kind="stable")
            stamps = stamps[order]
            poses = np.frombuffer(pose_rows, np.float64).reshape(-1, 3)[order]
            keep = np.append(stamps[1:] != stamps[:-1], True)  # the last of a repeated stamp
            stamps, poses = stamps[keep], poses[keep]
            spread = np.ptp(poses[:, :2], axis=0).max() if poses.shape[0] > 1 else 0.0
            yaw_spread = np.abs(_wrap(poses[:, 2] - poses[0, 2])).max()
            constant = spread < _CONSTANT and yaw_spread < _CONSTANT
            edge = Edge(parent, child, bool(constant), stamps, poses)
            edge.flipped = self.flipped_series.get((parent, child), False)
            if constant:
                edge.stamps_ns, edge.poses = stamps[:1], poses[:1]
            tree._add(edge, self.source)
        tree._check_acyclic(self.source)
        return tree


@dataclass(frozen=True, eq=False)
class TfTrack:
    """The pose of ``base`` in ``fixed`` through a TF tree, with :class:`~occfuse.core.poses.
    PoseTrack`'s lookup interface.

    A lookup composes the chain at the reading's own stamp (each dynamic edge interpolated
    there), as tf2 does; a stamp outside any dynamic edge's time range has no pose (the reading
    is refused and counted), never an extrapolated one. ``stamps_ns`` and ``xy`` are the chain's
    poses at its dynamic edges' stamps (for the grid's extent and the progress).
    """

    tree: TfTree
    fixed: str
    base: str
    stamps_ns: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray

    @classmethod
    def of(cls, tree: TfTree, fixed: str, base: str) -> TfTrack:
        """The track of ``base`` in ``fixed``; its samples where the chain has data."""
        stamps = tree.dynamic_stamps(fixed, base)
        if stamps.size == 0:
            stamps = np.zeros(1, np.int64)
        poses, valid = tree.lookup(fixed, base, stamps)
        valid &= np.isfinite(poses).all(axis=1)
        stamps, poses = stamps[valid], poses[valid]
        return cls(tree, fixed, base, stamps, poses[:, :2], poses[:, 2])

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    def lookup(self, stamps_ns: np.ndarray, max_gap_ns: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Poses (m, 3) at ``stamps_ns`` (NaN where not valid) and the validity mask.

        ``max_gap_ns`` is not used: TF edges are interpolated across their own gaps (a
        localiser publishes map -> odom at 1 Hz or less), and only a stamp outside an edge's
        time range is refused.
        """
        q = np.atleast_1d(np.asarray(stamps_ns, dtype=np.int64))
        poses, valid = self.tree.lookup(self.fixed, self.base, q)
        out = np.array(poses, dtype=np.float64)
        out[~valid] = np.nan
        return out, valid

    def pose_at(self, stamp_ns: int, max_gap_ns: int = 0) -> tuple[float, float, float] | None:
        """The pose at one stamp, ``None`` outside the buffer."""
        pose = self.tree.lookup_one(self.fixed, self.base, int(stamp_ns))
        if pose is None or not all(math.isfinite(v) for v in pose):
            return None
        return pose
