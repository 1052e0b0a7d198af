"""Sensor model throughput: laser scans/s and sonar rings/s into a 5 cm grid.

Targets (issue: Range-sensor grids): 360-beam 8 m laser scans >= 1,000 scans/s and >= 50x a
straightforward per-beam Bresenham loop in plain Python (run here, in the same process, on the
same scans); a 16-transducer sonar ring >= 500 rings/s. The sonar model (all readings of a ring
at once) is also timed against the per-reading reference of tests/support/sonar_reference.py
(the model as it was, run here on the same rings; the sonar filter is compared the same way),
aimed at 5x, measured 1.6-2x: per-cell work dominates. Prints figures; never fails on time.

Two kinds of laser scan: random ranges (0.5-8 m drawn afresh for every beam, 5 % max range: the
worst case for a polygon fill, every beam a spike) and scans of the sample world
(configs/worlds/normal.yaml ray-cast along the robot's own trajectory: what a log holds).

    python bench/build_grid.py
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from timing import best_of

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the per-reading sonar reference lives in tests/support

from occfuse.core.grid import GridSpec  # noqa: E402
from occfuse.core.mapping import LogOddsMap, logit  # noqa: E402
from occfuse.core.sensors.laser import LaserModel, integrate_scan  # noqa: E402
from occfuse.core.sensors.sonar import SonarModel, integrate_readings  # noqa: E402
from occfuse.core.sensors.sonar_filter import SonarFilter, classify_readings  # noqa: E402
from occfuse.sim.rangers import laser_scan  # noqa: E402
from occfuse.sim.trajectory import drive  # noqa: E402
from occfuse.sim.world import LaserSpec, Mount, faces, load_world  # noqa: E402
from tests.support import sonar_reference as reference  # noqa: E402

WORLD = ROOT / "configs" / "worlds" / "normal.yaml"

SPEC = GridSpec((-20.0, -20.0), 0.05, (800, 800))
RNG = np.random.default_rng(0)


def scans(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n poses wandering a room, and ranges of 360 beams (0.5-8 m, some max range)."""
    poses = np.column_stack(
        [RNG.uniform(-2, 2, n), RNG.uniform(-2, 2, n), RNG.uniform(-math.pi, math.pi, n)]
    )
    ranges = RNG.uniform(0.5, 8.0, (n, 360)).astype(np.float32)
    ranges[RNG.random((n, 360)) < 0.05] = np.inf
    return poses, np.radians(np.arange(-180.0, 180.0, 1.0)), ranges


def world_scans(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n 360-beam 8 m scans of the sample world from poses along the robot's trajectory."""
    world = load_world(WORLD)
    track = drive(world.robot)
    poses = track.at(np.linspace(0.0, track.duration, n))
    spec = LaserSpec(fov_deg=360.0, step_deg=1.0, max_range=8.0, mount=Mount(0.0, 0.0, 0.3))
    fc = faces(world)
    present = np.ones(len(fc.height), bool)
    ranges = np.stack([laser_scan(spec, p, fc, present, RNG) for p in poses])
    return poses, np.radians(-180.0 + np.arange(360.0)), ranges


def bresenham_loop(
    grid: np.ndarray,
    pose: np.ndarray,
    angles: np.ndarray,
    ranges: np.ndarray,
    lf: float,
    lo: float,
    lmin: float = logit(0.02),
    lmax: float = logit(0.98),
) -> None:
    """The straightforward way: per beam, per cell, in Python, with the same clamped update."""
    res, (ox, oy) = SPEC.resolution_m, SPEC.origin_m
    c0, r0 = int((pose[0] - ox) / res), int((pose[1] - oy) / res)
    for a, r in zip(angles, ranges, strict=True):
        hit = math.isfinite(r)
        d = r if hit else 4.0
        c1 = int((pose[0] + d * math.cos(pose[2] + a) - ox) / res)
        r1 = int((pose[1] + d * math.sin(pose[2] + a) - oy) / res)
        dc, dr = abs(c1 - c0), -abs(r1 - r0)
        sc, sr = (1 if c0 < c1 else -1), (1 if r0 < r1 else -1)
        err, c, rr = dc + dr, c0, r0
        while (c, rr) != (c1, r1):
            grid[rr, c] = max(lmin, grid[rr, c] + lf)
            e2 = 2 * err
            if e2 >= dr:
                err += dr
                c += sc
            if e2 <= dc:
                err += dc
                rr += sr
        if hit:
            grid[r1, c1] = min(lmax, grid[r1, c1] + lo)


def bresenham(c0: int, r0: int, c1: int, r1: int) -> list[tuple[int, int]]:
    """The cells of the line from (c0, r0) to (c1, r1), both included (textbook Bresenham)."""
    cells = []
    dc, dr = abs(c1 - c0), -abs(r1 - r0)
    sc, sr = (1 if c0 < c1 else -1), (1 if r0 < r1 else -1)
    err = dc + dr
    while True:
        cells.append((r0, c0))
        if (c0, r0) == (c1, r1):
            return cells
        e2 = 2 * err
        if e2 >= dr:
            err += dr
            c0 += sc
        if e2 <= dc:
            err += dc
            r0 += sr


def textbook_loop(
    grid: np.ndarray,
    pose: np.ndarray,
    angles: np.ndarray,
    ranges: np.ndarray,
    lf: float,
    lo: float,
    lmin: float = logit(0.02),
    lmax: float = logit(0.98),
) -> None:
    """The textbook way: a Bresenham function per beam, then a clamped update per cell."""
    res, (ox, oy) = SPEC.resolution_m, SPEC.origin_m
    c0, r0 = int((pose[0] - ox) / res), int((pose[1] - oy) / res)
    for a, r in zip(angles, ranges, strict=True):
        hit = math.isfinite(r)
        d = r if hit else 4.0
        c1 = int((pose[0] + d * math.cos(pose[2] + a) - ox) / res)
        r1 = int((pose[1] + d * math.sin(pose[2] + a) - oy) / res)
        cells = bresenham(c0, r0, c1, r1)
        for rr, cc in cells[:-1]:
            grid[rr, cc] = min(lmax, max(lmin, grid[rr, cc] + lf))
        rr, cc = cells[-1]
        grid[rr, cc] = min(lmax, max(lmin, grid[rr, cc] + (lo if hit else lf)))


def laser_case(title: str, poses: np.ndarray, angles: np.ndarray, ranges: np.ndarray) -> None:
    """Time occfuse and the two per-beam loops on the same scans; print scans/s and ratios."""
    model = LaserModel()
    grid = LogOddsMap(SPEC)
    integrate_scan(grid, tuple(poses[0]), angles, ranges[0], 0.05, 8.0, model)  # warm up

    def ours_once() -> None:
        for p, r in zip(poses, ranges, strict=True):
            integrate_scan(grid, (p[0], p[1], p[2]), angles, r, 0.05, 8.0, model)

    plain = np.zeros(SPEC.shape, np.float32)
    n_loop = 25

    def loop_once(step: Callable[..., None]) -> Callable[[], None]:
        def run() -> None:
            for p, r in zip(poses[:n_loop], ranges[:n_loop], strict=True):
                step(plain, p, angles, r, logit(0.35), logit(0.75))

        return run

    ours = len(poses) / best_of(ours_once, 3)
    loop = n_loop / best_of(loop_once(bresenham_loop), 3)
    book = n_loop / best_of(loop_once(textbook_loop), 3)
    print(f"laser, 360 beams, 8 m, 5 cm cells: {title}")
    print(f"  occfuse (OpenCV wedges + lines)     {ours:8.0f} scans/s   target >= 1000")
    print(
        f"  per-beam loop, textbook Bresenham   {book:8.1f} scans/s   ratio {ours / book:5.1f} x"
        "   target >= 50"
    )
    print(
        f"  per-beam loop, hand-inlined         {loop:8.1f} scans/s   ratio {ours / loop:5.1f} x"
        "   (a stricter baseline)"
    )


def main() -> None:
    laser_case("random ranges (worst case)", *scans(2000))
    laser_case("scans of the sample world", *world_scans(2000))

    sonar_case()
    sonar_filter_case()


def sonar_rings(n_rings: int) -> tuple[np.ndarray, np.ndarray]:
    """n 16-transducer rings: poses (n, 16, 3) and ranges (n, 16) 0.3-5 m, 20 % max range."""
    axes = 2 * math.pi * np.arange(16) / 16
    rings = RNG.uniform(0.3, 5.0, (n_rings, 16))
    rings[RNG.random((n_rings, 16)) < 0.2] = 10.7
    robots, _, _ = scans(n_rings)
    ang = robots[:, 2:3] + axes
    poses = np.stack(
        [robots[:, :1] + 0.2 * np.cos(ang), robots[:, 1:2] + 0.2 * np.sin(ang), ang], axis=-1
    )
    return poses, rings


SONAR_FOV, SONAR_RMIN, SONAR_RMAX = np.full(16, math.radians(27.0)), np.full(16, 0.15), 10.7


def laser_map() -> LogOddsMap:
    """A laser map of 20 random scans around the rings' poses (the sonar's surfaces)."""
    laser = LogOddsMap(SPEC)
    lp, angles, lr = scans(20)
    for p, r in zip(lp, lr, strict=True):
        integrate_scan(laser, (p[0], p[1], p[2]), angles, r, 0.05, 8.0, LaserModel())
    return laser


def sonar_case() -> None:
    """Time the batched sonar model and the per-reading reference on the same rings."""
    poses, rings = sonar_rings(1000)
    rmax = np.full(16, SONAR_RMAX)
    n_ref = 200
    walls = laser_map()

    def run(integrate: Callable[..., object], n: int, surfaces: bool) -> Callable[[], None]:
        def once() -> None:
            grid = LogOddsMap(SPEC)
            if surfaces:  # (the sonar's free cones then read the laser's walls)
                grid.logodds[:] = walls.logodds
            for p, r in zip(poses[:n], rings[:n], strict=True):
                integrate(grid, p, r, SONAR_FOV, SONAR_RMIN, rmax, SonarModel(), None, surfaces)

        return once

    for surfaces in (False, True):
        ours = len(poses) / best_of(run(integrate_readings, len(poses), surfaces), 3)
        ref = n_ref / best_of(run(reference.integrate_readings, n_ref, surfaces), 3)
        what = "one grid with the laser (surface_aware)" if surfaces else "a sonar grid"
        print(f"sonar ring, 16 transducers, 27 degrees, 0.3-5 m (20 % max range): {what}")
        print(
            f"  occfuse (Elfes cones, one ring at once) {ours:8.0f} rings/s {ours * 16:9.0f}"
            " readings/s   target >= 500 rings/s"
        )
        print(
            f"  per-reading reference                  {ref:8.0f} rings/s {ref * 16:9.0f}"
            f" readings/s   ratio {ours / ref:5.1f} x   (aim 5)"
        )


def sonar_filter_case() -> None:
    """Time the batched sonar filter and the per-reading one against a laser map."""
    poses, rings = sonar_rings(300)
    laser = laser_map()
    is_max = rings >= SONAR_RMAX - 0.05
    params = SonarFilter()

    def ours_once() -> None:
        for p, r, m in zip(poses, rings, is_max, strict=True):
            classify_readings(
                laser.logodds, SPEC, p, r, SONAR_FOV, SONAR_RMIN, np.full(16, SONAR_RMAX), m, params
            )

    def ref_once() -> None:
        for p, r, m in zip(poses, rings, is_max, strict=True):
            for k in range(16):
                reference.classify_reading(
                    laser.logodds, SPEC, p[k], r[k], SONAR_FOV[k], 0.15, SONAR_RMAX, m[k], params
                )

    ours = len(poses) / best_of(ours_once, 3)
    ref = len(poses) / best_of(ref_once, 3)
    print("sonar filter by laser, the same rings (max-range cones reach 10.7 m)")
    print(
        f"  occfuse (one ring at once)             {ours:8.0f} rings/s {ours * 16:9.0f} readings/s"
    )
    print(
        f"  per-reading reference                  {ref:8.0f} rings/s {ref * 16:9.0f}"
        f" readings/s   ratio {ours / ref:5.1f} x"
    )


if __name__ == "__main__":
    main()
