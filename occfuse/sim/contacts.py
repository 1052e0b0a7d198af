"""Where the simulated robot would touch a wall or an obstacle.

A real robot cannot drive through a box, but a world file's waypoints can send it through one;
the log is then one no robot could record, and build-grid's footprint evidence (the robot's
disc along its trajectory is free) erases the obstacle from every grid. :func:`contacts` finds
each wall and obstacle the robot's disc overlaps while it is present, so that ``simulate``
can say so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occfuse.sim.trajectory import Trajectory
from occfuse.sim.world import World

_CHUNK = 4096  # poses per block of the pose x segment distance matrix


@dataclass(frozen=True)
class Contact:
    """The robot's closest approach to one wall or obstacle it overlaps."""

    what: str  # "wall 2", "obstacle 'tray'", ...
    distance_m: float  # from the robot's centre to the shape (0 inside it)
    t_s: float  # when, from the log's start
    x: float
    y: float


def contacts(world: World, traj: Trajectory) -> list[Contact]:
    """Every wall and obstacle that comes within the robot's radius of its centre.

    Walls count with half their ``thickness`` (the pattern grid draws them that thick);
    obstacles with ``present`` only while present. Sorted by distance, closest first.
    """
    radius = world.robot.radius
    xy, t = traj.pose[:, :2], traj.t
    found: list[Contact] = []
    for k, wall in enumerate(world.walls):
        pts = np.asarray(wall.points, float)
        if wall.closed:
            pts = np.vstack([pts, pts[:1]])
        d = _distance_to_segments(xy, pts[:-1], pts[1:]) - wall.thickness / 2
        found += _closest(f"wall {k}", d, radius, t, xy)
    for k, ob in enumerate(world.obstacles):
        poly = np.asarray(ob.polygon, float)
        closed = np.vstack([poly, poly[:1]])
        d = _distance_to_segments(xy, closed[:-1], closed[1:])
        d = np.where(_inside(xy, poly), 0.0, d)
        if ob.present is not None:
            d = np.where((t >= ob.present[0]) & (t < ob.present[1]), d, np.inf)
        found += _closest(f"obstacle {repr(ob.name) if ob.name else k}", d, radius, t, xy)
    return sorted(found, key=lambda c: c.distance_m)


def _closest(
    what: str, d: np.ndarray, radius: float, t: np.ndarray, xy: np.ndarray
) -> list[Contact]:
    i = int(np.argmin(d))
    if not d[i] < radius:
        return []
    return [Contact(what, max(0.0, float(d[i])), float(t[i]), float(xy[i, 0]), float(xy[i, 1]))]


def _distance_to_segments(xy: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) distance from each point to the nearest of the segments ``a[j] - b[j]``."""
    out = np.empty(len(xy))
    ab = b - a
    len2 = np.maximum((ab * ab).sum(axis=1), 1e-300)
    for s in range(0, len(xy), _CHUNK):
        p = xy[s : s + _CHUNK, None, :] - a[None]  # (m, k, 2)
        u = np.clip((p * ab[None]).sum(axis=2) / len2, 0.0, 1.0)
        q = p - u[..., None] * ab[None]
        out[s : s + _CHUNK] = np.sqrt((q * q).sum(axis=2)).min(axis=1)
    return out


def _inside(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule: which points lie inside the polygon."""
    x, y = xy[:, :1], xy[:, 1:]
    x0, y0 = poly[:, 0][None], poly[:, 1][None]
    x1, y1 = np.roll(poly[:, 0], -1)[None], np.roll(poly[:, 1], -1)[None]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.asarray((crosses & (x < at)).sum(axis=1) % 2 == 1)
