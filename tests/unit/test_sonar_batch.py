"""The batched sonar model and filter against the per-reading reference (tests/support)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from occfuse.core.grid import GridSpec
from occfuse.core.mapping import LogOddsMap
from occfuse.core.sensors.laser import LaserModel, integrate_scan
from occfuse.core.sensors.sonar import SonarModel, cone_cells, integrate_readings
from occfuse.core.sensors.sonar_filter import SonarFilter, classify_readings
from tests.support import sonar_reference as ref

SPEC = GridSpec((-10.0, -10.0), 0.05, (400, 400))  # 20 m square, 5 cm cells
LOGIT_CLAMP = 3.8  # inside the default clamp, |l| <= 3.89


def ring(
    rng: np.random.Generator, k: int, separate: bool, reach: float = 2.0
) -> tuple[np.ndarray, ...]:
    """k readings: poses (k, 3), ranges, fov, min_range, max_range.

    ``separate``: each reading's apex in its own 5 m square of SPEC, its cone no longer than
    ``reach`` (< 2.5 m): no two cones share a cell. Otherwise a 16-transducer-like ring.
    """
    if separate:
        cell = rng.permutation(16)[:k]
        x = -7.5 + 5.0 * (cell % 4) + rng.uniform(-0.2, 0.2, k)
        y = -7.5 + 5.0 * (cell // 4) + rng.uniform(-0.2, 0.2, k)
        yaw = rng.uniform(-4.0, 4.0, k)
    else:
        yaw = rng.uniform(-math.pi, math.pi) + 2 * math.pi * np.arange(k) / k
        x = rng.uniform(-1, 1) + 0.2 * np.cos(yaw)
        y = rng.uniform(-1, 1) + 0.2 * np.sin(yaw)
    fov = np.radians(rng.uniform(5.0, 120.0 if separate else 30.0, k))
    r = rng.uniform(0.05, reach, k)
    rmax = np.full(k, reach - 0.1)
    rmin = rng.uniform(0.0, 0.3, k)
    return np.column_stack([x, y, yaw]), r, fov, rmin, rmax


def prefilled(rng: np.random.Generator) -> np.ndarray:
    """A map holding evidence already (clamped), as a grid with the laser would."""
    lg = np.clip(rng.normal(0.0, 1.5, SPEC.shape), -LOGIT_CLAMP, LOGIT_CLAMP)
    lg[rng.random(SPEC.shape) < 0.3] = 0.0  # unknown cells
    return lg.astype(np.float32)


def both(
    start: np.ndarray, readings: tuple[np.ndarray, ...], model: SonarModel, **kw: object
) -> tuple[LogOddsMap, LogOddsMap, tuple, tuple]:
    """The batched and the reference update of copies of ``start``, and their stats."""
    ours, theirs = LogOddsMap(SPEC), LogOddsMap(SPEC)
    ours.logodds[:] = start
    theirs.logodds[:] = start
    s1 = integrate_readings(ours, *readings, model, **kw)  # type: ignore[arg-type]
    s2 = ref.integrate_readings(theirs, *readings, model, **kw)  # type: ignore[arg-type]
    return ours, theirs, (s1.used, s1.max_range, s1.invalid), (s2.used, s2.max_range, s2.invalid)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("surfaces", [False, True])
@pytest.mark.parametrize("policy", ["ignore", "clear"])
def test_separate_cones_equal_the_per_reading_model_exactly(
    seed: int, surfaces: bool, policy: str
) -> None:
    rng = np.random.default_rng(seed)
    readings = ring(rng, 16, separate=True)
    readings[1][rng.random(16) < 0.2] = readings[4][0]  # some max-range readings
    mark = rng.random(16) < 0.7
    model = SonarModel(max_range_policy=policy, clear_range=1.5)  # type: ignore[arg-type]
    start = prefilled(rng) if surfaces else np.zeros(SPEC.shape, np.float32)
    ours, theirs, s1, s2 = both(start, readings, model, mark=mark, surfaces=surfaces)
    assert s1 == s2
    assert np.array_equal(ours.logodds, theirs.logodds)


@pytest.mark.parametrize("seed", range(4))
def test_one_ring_on_a_fresh_map_equals_the_per_reading_model(seed: int) -> None:
    """Overlapping cones, no surfaces, no clamp reached: the sums are the same float32 sums."""
    rng = np.random.default_rng(100 + seed)
    readings = ring(rng, 16, separate=False, reach=5.0)
    ours, theirs, s1, s2 = both(np.zeros(SPEC.shape, np.float32), readings, SonarModel())
    assert s1 == s2
    assert np.array_equal(ours.logodds, theirs.logodds)


def test_overlapping_rings_stay_close_to_the_per_reading_model() -> None:
    """Many rings over a laser-like map, surface-aware: the in-ring order is all that differs.

    The reference lets a reading see (surfaces) and clamp the updates of the ring's earlier
    readings; the batched ring reads the map as it was before the ring and clamps once. On
    200 overlapping rings the maps stay within 0.01 in log-odds in every cell (the clamp is
    3.89; measured 0.003), and 99 % of the cells are equal.
    """
    rng = np.random.default_rng(7)
    ours, theirs = LogOddsMap(SPEC), LogOddsMap(SPEC)
    start = prefilled(rng)
    ours.logodds[:] = start
    theirs.logodds[:] = start
    for _ in range(200):
        readings = ring(rng, 16, separate=False, reach=4.0)
        integrate_readings(ours, *readings, SonarModel(), None, True)
        ref.integrate_readings(theirs, *readings, SonarModel(), None, True)
    diff = np.abs(ours.logodds - theirs.logodds)
    assert diff.max() <= 0.01
    assert (diff == 0).mean() >= 0.99


@pytest.mark.parametrize("seed", range(4))
def test_cone_cells_are_the_per_reading_windows_cells(seed: int) -> None:
    """Any width below π, apices inside, near and outside the grid, reaches up to 30 m."""
    rng = np.random.default_rng(200 + seed)
    k = 40
    poses = np.column_stack(
        [rng.uniform(-14, 14, k), rng.uniform(-14, 14, k), rng.uniform(-7, 7, k)]
    )
    reach = rng.uniform(0.01, 30.0, k)
    width = rng.uniform(0.001, math.pi - 1e-6, k)
    r_min = rng.uniform(0.0, 0.5, k)
    got = cone_cells(SPEC, poses, reach, width, r_min)
    assert got.phi is not None and np.all(np.diff(got.owner) >= 0)
    for i in range(k):
        one = ref.cone_cells(SPEC, poses[i], reach[i], width[i], r_min[i])
        mine = got.owner == i
        if one is None:
            assert not mine.any()
            continue
        rr, cc = np.nonzero(one.inside)
        flat = (one.r0 + rr) * SPEC.shape[1] + one.c0 + cc
        assert np.array_equal(got.flat[mine], flat)
        assert np.array_equal(got.d[mine], one.d)
        np.testing.assert_allclose(got.phi[mine], one.phi, rtol=0, atol=1e-12)


def test_edge_cases_behave_as_the_per_reading_model() -> None:
    k = 9
    poses = np.zeros((k, 3))
    poses[0] = (40.0, 40.0, 0.0)  # the cone wholly off the grid
    poses[1] = (9.5, 9.5, 0.7)  # partly outside
    poses[2] = (-9.9, 0.0, math.pi)  # pointing out of the grid from its edge
    poses[3] = (0.0, 0.0, 0.3)  # r below r_min
    poses[4] = (1.0, 1.0, 1.0)  # max range, cleared
    poses[5] = (2.0, -3.0, 0.5)  # r = inf (max range)
    poses[6] = (-3.0, 2.0, 0.1)  # NaN range
    poses[7] = (3.0, 3.0, np.inf)  # a corrupt pose
    poses[8] = (-4.0, -4.0, 0.2)  # a cone narrower than a cell
    r = np.array([2.0, 2.0, 2.0, 0.1, 5.0, np.inf, np.nan, 2.0, 0.3])
    fov = np.radians([30.0, 30.0, 30.0, 30.0, 30.0, 30.0, 30.0, 30.0, 0.01])
    rmin, rmax = np.full(k, 0.15), np.full(k, 5.0)
    model = SonarModel(max_range_policy="clear", clear_range=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ours, theirs, s1, s2 = both(
            np.zeros(SPEC.shape, np.float32), (poses, r, fov, rmin, rmax), model
        )
    assert s1 == s2 == (4, 2, 3)  # (r < r_min counts invalid)
    assert np.array_equal(ours.logodds, theirs.logodds)
    assert ours.logodds.any()
    # nothing to draw: the map is untouched; a spent map still refuses a cone
    m = LogOddsMap(SPEC)
    integrate_readings(m, poses[:1], r[:1], fov[:1], rmin[:1], rmax[:1], model)
    assert not m.logodds.any()
    m.to_grid()
    with pytest.raises(RuntimeError, match="spent"):
        integrate_readings(m, poses[1:2], r[1:2], fov[1:2], rmin[1:2], rmax[1:2], model)
    integrate_readings(m, poses[:0], r[:0], fov[:0], rmin[:0], rmax[:0], model)  # (no reading)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("widest", [60.0, 170.0])
def test_the_filter_decides_as_the_per_reading_filter(seed: int, widest: float) -> None:
    rng = np.random.default_rng(300 + seed)
    laser = LogOddsMap(SPEC)
    angles = np.radians(np.arange(-180.0, 180.0, 1.0))
    for _ in range(5):
        pose = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3))
        integrate_scan(laser, pose, angles, rng.uniform(0.5, 6.0, 360), 0.05, 8.0, LaserModel())
    k = 64
    poses = np.column_stack([rng.uniform(-4, 4, k), rng.uniform(-4, 4, k), rng.uniform(-4, 4, k)])
    r = rng.uniform(0.2, 7.0, k)
    r[rng.random(k) < 0.1] = np.nan
    width = np.radians(rng.uniform(10.0, widest, k))
    width[0] = np.nan
    r_min = np.full(k, 0.15)
    max_range = np.full(k, 8.0)
    is_max = rng.random(k) < 0.2
    params = SonarFilter()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = classify_readings(
            laser.logodds, SPEC, poses, r, width, r_min, max_range, is_max, params
        )
    want = [
        ref.classify_reading(
            laser.logodds, SPEC, poses[i], r[i], width[i], 0.15, 8.0, bool(is_max[i]), params
        )
        for i in range(k)
    ]
    assert got.tolist() == want
    assert len(set(want)) >= (4 if widest < 90 else 3)  # (every decision occurs, or most)
