"""The robot's motion: a unicycle driving smoothly through waypoints.

The robot turns toward the next waypoint at no more than ``max_turn_rate`` and drives at
``speed``, slowing in proportion while the heading error is large, so paths are smooth arcs at a
realistic speed (like a differential-drive base under a pure-pursuit controller). A waypoint is
reached within 5 cm; optional stops hold the robot still there. Integrated at 100 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from occfuse.sim.world import Robot

DT = 0.01  # s, integration step
REACHED = 0.05  # m


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Ground-truth motion sampled every ``DT``: ``t`` (n,) s from the start; ``pose`` (n, 3)."""

    t: np.ndarray
    pose: np.ndarray

    @cached_property
    def _yaw_unwrapped(self) -> np.ndarray:
        """The yaw without 2-pi jumps, computed once (``at`` is called for every reading)."""
        return np.unwrap(self.pose[:, 2])

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return float(self.t[-1])

    def at(self, times: np.ndarray) -> np.ndarray:
        """Poses (m, 3) at ``times`` (s), interpolated (yaw along the shorter arc)."""
        times = np.clip(np.asarray(times, float), 0.0, self.duration)
        x = np.interp(times, self.t, self.pose[:, 0])
        y = np.interp(times, self.t, self.pose[:, 1])
        yaw = np.interp(times, self.t, self._yaw_unwrapped)
        return np.stack([x, y, (yaw + math.pi) % (2 * math.pi) - math.pi], axis=1)


def _stop_times(robot: Robot) -> list[float]:
    n = len(robot.waypoints)
    if not robot.stops:
        return [0.0] * n
    if len(robot.stops) == 1:
        return [robot.stops[0]] * n
    return [*robot.stops, *([0.0] * max(0, n - len(robot.stops)))][:n]


def drive(robot: Robot, max_time: float = 3600.0) -> Trajectory:
    """Integrate the robot's motion through its waypoints.

    Raises
    ------
    ValueError
        A waypoint is not reached within ``max_time`` (it orbits it: turn rate too low for the
        speed, ``speed / max_turn_rate`` larger than the approach allows).
    """
    x, y, yaw = robot.start
    ts, poses = [0.0], [(x, y, yaw)]
    t = 0.0
    limit = robot.duration if robot.duration is not None else max_time
    stops = _stop_times(robot)
    for (gx, gy), stop in zip(robot.waypoints, stops, strict=True):
        start_t = t
        while math.hypot(gx - x, gy - y) > REACHED and t < limit:
            err = math.atan2(gy - y, gx - x) - yaw
            err = (err + math.pi) % (2 * math.pi) - math.pi
            w = max(-robot.max_turn_rate, min(robot.max_turn_rate, 2.0 * err))
            v = robot.speed * max(0.0, math.cos(err)) ** 2
            # slow down near the waypoint so the turn radius fits the remaining distance
            v = min(v, max(0.05, 1.5 * math.hypot(gx - x, gy - y)) * robot.max_turn_rate)
            yaw += w * DT
            x += v * math.cos(yaw) * DT
            y += v * math.sin(yaw) * DT
            t += DT
            ts.append(t)
            poses.append((x, y, yaw))
            if t - start_t > max_time:
                raise ValueError(f"waypoint ({gx}, {gy}) not reached")
        n_stop = round(stop / DT)
        for _ in range(n_stop):
            t += DT
            ts.append(t)
            poses.append((x, y, yaw))
    for _ in range(round(robot.end_pause / DT)):
        t += DT
        ts.append(t)
        poses.append((x, y, yaw))
    if robot.duration is not None:
        while t < robot.duration - 1e-9:
            t += DT
            ts.append(t)
            poses.append((x, y, yaw))
    arr = np.array(poses)
    arr[:, 2] = (arr[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return Trajectory(np.array(ts), arr)
