"""The simulated laser and sonar against geometry with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from occfuse.sim.rangers import laser_scan, sonar_ring
from occfuse.sim.world import (
    Colour,
    LaserSpec,
    Mount,
    Obstacle,
    Robot,
    SonarSpec,
    Wall,
    World,
    faces,
)

RNG = np.random.default_rng(0)


def world_of(walls: list[Wall], obstacles: list[Obstacle] | None = None) -> World:
    return World(
        robot=Robot(start=(0.0, 0.0, 0.0)), walls=tuple(walls), obstacles=tuple(obstacles or ())
    )


def wall(
    p0: tuple[float, float], p1: tuple[float, float], surface: str = "matte", height: float = 2.5
) -> Wall:
    return Wall(
        points=(p0, p1),
        height=height,
        surface=surface,  # type: ignore[arg-type]
        colour=Colour(rgb=(200.0, 200.0, 200.0)),
    )


def box(x0: float, y0: float, x1: float, y1: float, height: float) -> Obstacle:
    return Obstacle(polygon=((x0, y0), (x1, y0), (x1, y1), (x0, y1)), height=height)


def one_sonar(**kw: float) -> SonarSpec:
    return SonarSpec(count=1, ring_radius=0.0, noise=0.0, **kw)


def test_laser_reads_a_wall_exactly_and_passes_low_boxes_and_glass() -> None:
    spec = LaserSpec(mount=Mount(z=0.3), fov_deg=90.0, step_deg=15.0, noise=0.0)
    w = world_of(
        [wall((2.0, -5.0), (2.0, 5.0)), wall((1.0, -5.0), (1.0, 5.0), "glass")],
        [box(1.2, -0.1, 1.4, 0.1, height=0.15)],
    )
    f = faces(w)
    r = laser_scan(spec, np.zeros(3), f, np.ones(len(f.height), bool), RNG)
    angles = np.radians(np.arange(-45.0, 46.0, 15.0))
    assert r == pytest.approx(2.0 / np.cos(angles), abs=1e-6)
    tall = world_of([wall((2.0, -5.0), (2.0, 5.0))], [box(1.2, -0.1, 1.4, 0.1, height=0.5)])
    f2 = faces(tall)
    r2 = laser_scan(spec, np.zeros(3), f2, np.ones(len(f2.height), bool), RNG)
    assert r2[3] == pytest.approx(1.2)


def test_laser_no_hit_policy_and_blind_fault() -> None:
    w = world_of([wall((20.0, -1.0), (20.0, 1.0))])
    f = faces(w)
    mask = np.ones(len(f.height), bool)
    inf_spec = LaserSpec(max_range=8.0, noise=0.0)
    assert np.isinf(laser_scan(inf_spec, np.zeros(3), f, mask, RNG)).all()
    max_spec = LaserSpec(max_range=8.0, noise=0.0, max_reading="range_max")
    assert (laser_scan(max_spec, np.zeros(3), f, mask, RNG) == 8.0).all()
    near = world_of([wall((2.0, -9.0), (2.0, 9.0))])
    fn = faces(near)
    blind = laser_scan(inf_spec, np.zeros(3), fn, np.ones(len(fn.height), bool), RNG, blind=True)
    assert np.isinf(blind).all()


def test_sonar_specular_dropout_on_oblique_smooth_wall() -> None:
    spec = one_sonar(beam_width_deg=27.0)
    for surface in ("smooth", "matte"):
        for incidence in (0.0, 10.0, 30.0, 50.0):
            a = math.radians(incidence)
            # a wall 2 m away whose normal makes `incidence` with the transducer axis (+x)
            n = np.array([math.cos(a), math.sin(a)])
            t = np.array([-n[1], n[0]])
            p0, p1 = 2.0 * n - 6 * t, 2.0 * n + 6 * t
            w = world_of([wall(tuple(p0), tuple(p1), surface)])
            f = faces(w)
            r = sonar_ring(spec, np.zeros(3), f, np.ones(len(f.height), bool), RNG)[0]
            if surface == "smooth" and incidence > 13.5:
                assert r == spec.max_range, (surface, incidence)
            else:
                # nearest point of the wall inside the cone: along the normal if the normal
                # lies in the cone, else along the cone edge nearest to it
                off = max(0.0, incidence - 13.5)
                assert r == pytest.approx(2.0 / math.cos(math.radians(off)), rel=1e-9)


def test_sonar_closes_a_doorway_that_the_laser_sees_open() -> None:
    walls = [
        wall((3.0, -5.0), (3.0, -0.5)),
        wall((3.0, 0.5), (3.0, 5.0)),
        wall((8.0, -5.0), (8.0, 5.0)),
    ]
    w = world_of(walls)
    f = faces(w)
    mask = np.ones(len(f.height), bool)
    r = sonar_ring(one_sonar(beam_width_deg=27.0), np.zeros(3), f, mask, RNG)[0]
    jamb = math.hypot(3.0, 0.5)
    assert r == pytest.approx(jamb, rel=1e-9)  # the echo comes from the door frame
    laser = laser_scan(LaserSpec(fov_deg=2.0, step_deg=1.0, noise=0.0), np.zeros(3), f, mask, RNG)
    assert laser[1] == pytest.approx(8.0)  # straight through the door


def test_sonar_sees_low_boxes_and_crosstalk_shortens() -> None:
    w = world_of([wall((5.0, -5.0), (5.0, 5.0))], [box(1.0, -0.2, 1.3, 0.2, height=0.15)])
    f = faces(w)
    mask = np.ones(len(f.height), bool)
    r = sonar_ring(one_sonar(height=0.2), np.zeros(3), f, mask, RNG)[0]
    assert r == pytest.approx(1.0)
    rng = np.random.default_rng(3)
    spec = SonarSpec(count=16, noise=0.0, crosstalk=1.0)
    clean = sonar_ring(SonarSpec(count=16, noise=0.0), np.zeros(3), f, mask, rng)
    noisy = sonar_ring(spec, np.zeros(3), f, mask, rng)
    assert (noisy <= clean + 1e-9).all() and (noisy < clean - 1e-6).mean() > 0.9
