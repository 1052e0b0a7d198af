"""Inverse sensor models on hand-made scans with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from occfuse.core.grid import GridSpec
from occfuse.core.mapping import LogOddsMap, logit
from occfuse.core.sensors.laser import LaserModel, integrate_scan
from occfuse.core.sensors.sonar import SonarModel, integrate_readings
from occfuse.core.sensors.sonar_filter import (
    FREE_ONLY,
    KEEP,
    REMOVE,
    UNVERIFIED,
    SonarFilter,
    classify_reading,
)

SPEC = GridSpec((-1.0, -2.0), 0.05, (80, 100))  # x in [-1, 4), y in [-2, 2)


def cell(x: float, y: float) -> tuple[int, int]:
    r, c = SPEC.world_to_cell(np.array([x]), np.array([y]))
    return int(r[0]), int(c[0])


def wall_scan(dist: float = 2.0, fov_deg: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    angles = np.radians(np.arange(-fov_deg / 2, fov_deg / 2 + 0.1, 1.0))
    return angles, dist / np.cos(angles)


def test_scan_of_a_wall_frees_up_to_it_and_marks_it() -> None:
    m = LogOddsMap(SPEC)
    angles, ranges = wall_scan(2.02)
    integrate_scan(m, (0.0, 0.0, 0.0), angles, ranges, 0.05, 8.0, LaserModel())
    lo, lf = logit(0.75), logit(0.35)
    # every end point's cell is a hit
    ex, ey = ranges * np.cos(angles), ranges * np.sin(angles)
    r, c = SPEC.world_to_cell(ex, ey)
    assert np.allclose(m.logodds[r, c], lo)
    # along the axis every cell from the sensor to the one before the wall is free
    for x in np.arange(0.025, 1.99, 0.05):
        assert m.logodds[cell(x, 0.0)] == pytest.approx(lf), x
    # nothing behind the wall is touched, nothing outside the field of view either
    rows, cols = np.nonzero(m.logodds != 0)
    xs, ys = SPEC.cell_to_world(rows, cols)
    assert xs.max() < 2.02 + 0.05
    bearing = np.degrees(np.arctan2(ys, xs))
    slack = np.degrees(np.arcsin(np.minimum(1.0, 0.75 * 0.05 / np.hypot(xs, ys))))
    assert (np.abs(bearing) <= 30.0 + slack + 1e-9).all()
    # free cells lie in front of the wall
    assert (m.logodds[(rows, cols)][xs > 2.02 - 0.025] >= 0).all()


def test_a_hit_is_not_erased_by_a_neighbouring_beam_in_the_same_scan() -> None:
    m = LogOddsMap(SPEC)
    # beam 0 ends at (1.0, 0.0); beam 1 passes through that cell to 3 m
    angles = np.array([0.0, 0.0])
    ranges = np.array([1.0, 3.0])
    integrate_scan(m, (0.0, 0.0, 0.0), angles, ranges, 0.05, 8.0, LaserModel())
    assert m.logodds[cell(1.0, 0.0)] == pytest.approx(logit(0.75))


def test_a_pole_casts_a_shadow_and_its_neighbours_still_see_the_wall() -> None:
    # a full circle of beams 1 degree apart from a cell centre, on a round wall at 3 m; the
    # beam along +x hits a pole at 1 m
    spec = GridSpec((-4.0, -4.0), 0.05, (160, 160))
    sx, sy = 0.025, 0.025
    m = LogOddsMap(spec)
    angles = np.radians(np.arange(-180.0, 180.0, 1.0))
    ranges = np.full(angles.size, 3.0)
    ranges[180] = 1.0
    integrate_scan(m, (sx, sy, 0.0), angles, ranges, 0.05, 8.0, LaserModel())

    def at(d: float, deg: float) -> float:
        r, c = spec.world_to_cell(
            np.array([sx + d * math.cos(math.radians(deg))]),
            np.array([sy + d * math.sin(math.radians(deg))]),
        )
        return float(m.logodds[r[0], c[0]])

    assert at(1.0, 0.0) == pytest.approx(logit(0.75))  # the pole
    assert at(0.95, 0.0) == pytest.approx(logit(0.35))  # the cell before it
    # the pole's shadow: its row from where the neighbouring beams (1 degree off) have left it
    # to the wall is not freed by any wedge or beam. Exactly they leave it at
    # 0.025 / tan 1 deg = 1.43 m; rasterised between end points rounded to cells (as Bresenham
    # is) by 1.95 m here
    for d in np.arange(2.0, 2.95, 0.05):
        assert at(d, 0.0) == 0.0, d
    # the neighbouring beams still free their way to the wall, and mark it
    for deg in (-1.0, 1.0):
        for d in np.arange(0.1, 2.9, 0.1):
            if abs(d - 1.0) > 0.06:  # (the pole's cell, which they pass through, stays a hit)
                assert at(d, deg) == pytest.approx(logit(0.35)), (deg, d)
        assert at(3.0, deg) == pytest.approx(logit(0.75))
    # nothing beyond the wall
    rows, cols = np.nonzero(m.logodds != 0)
    xs, ys = spec.cell_to_world(rows, cols)
    assert np.hypot(xs - sx, ys - sy).max() < 3.0 + 0.05


@pytest.mark.filterwarnings("error")
def test_an_absurd_range_frees_its_beam_to_the_grid_edge_like_a_long_one() -> None:
    # a driver that reports range_max = inf, and one beam "hits" at 10^8 m
    angles = np.radians(np.arange(-30.0, 31.0, 1.0))
    maps = []
    for far in (1e8, 50.0):
        m = LogOddsMap(SPEC)
        ranges = np.full(angles.size, 2.0)
        ranges[30] = far
        integrate_scan(m, (0.0, 0.0, 0.0), angles, ranges, 0.05, math.inf, LaserModel())
        maps.append(m.logodds)
    assert np.array_equal(maps[0], maps[1])
    assert maps[0][cell(3.975, 0.0)] == pytest.approx(logit(0.35))  # freed to the grid's edge


def test_max_range_clears_without_marking_and_bad_readings_are_counted() -> None:
    m = LogOddsMap(SPEC)
    angles = np.radians([-10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0])
    ranges = np.array([np.inf, 8.0, np.nan, -1.0, 0.01, -np.inf, 9.0])
    stats = integrate_scan(
        m, (0.0, 0.0, 0.0), angles, ranges, 0.05, 8.0, LaserModel(clear_range=1.5)
    )
    assert (stats.used, stats.max_range, stats.invalid) == (0, 3, 4)
    assert (m.logodds <= 0).all()
    rows, cols = np.nonzero(m.logodds)
    xs, ys = SPEC.cell_to_world(rows, cols)
    dist, bearing = np.hypot(xs, ys), np.degrees(np.arctan2(ys, xs))
    assert dist.max() <= 1.5 + 0.05  # cleared to clear_range, not to the 8 m max range
    assert ((dist > 1.4) & (np.abs(bearing + 10.0) < 2.0)).any()  # the inf beam
    assert ((dist > 1.4) & (np.abs(bearing - 20.0) < 2.0)).any()  # the 9 m >= range_max beam


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(0.0, 10.0)),
        min_size=1,
        max_size=40,
    ),
    st.floats(-1.0, 4.0),
    st.floats(-2.0, 2.0),
    st.floats(-4.0, 4.0),
)
def test_any_ranges_never_raise_and_twice_is_never_less_certain(
    ranges: list[float], x: float, y: float, yaw: float
) -> None:
    m = LogOddsMap(SPEC)
    r = np.array(ranges)
    angles = np.linspace(-1.0, 1.0, r.size)
    integrate_scan(m, (x, y, yaw), angles, r, 0.05, 8.0, LaserModel())
    once = np.abs(m.logodds).copy()
    integrate_scan(m, (x, y, yaw), angles, r, 0.05, 8.0, LaserModel())
    assert (np.abs(m.logodds) >= once - 1e-6).all()
    assert np.isfinite(m.logodds).all()


def test_corrupt_angles_and_fields_of_view_are_invalid_readings_not_errors() -> None:
    # a LaserScan with a NaN angle_min or an infinite angle_increment; a Range with a NaN, zero
    # or 180-degree field of view, or a NaN pose
    m = LogOddsMap(SPEC)
    angles = np.linspace(-1.0, 1.0, 10)
    angles[[3, 5]] = [np.nan, np.inf]
    stats = integrate_scan(m, (0.0, 0.0, 0.0), angles, np.full(10, 2.0), 0.05, 8.0, LaserModel())
    assert (stats.used, stats.max_range, stats.invalid) == (8, 0, 2)
    stats = integrate_scan(
        m, (0.0, 0.0, 0.0), np.full(10, np.nan), np.full(10, 2.0), 0.05, 8.0, LaserModel()
    )
    assert (stats.used, stats.invalid) == (0, 10)
    m = LogOddsMap(SPEC)
    poses = np.zeros((5, 3))
    poses[4, 0] = np.nan
    fov = np.radians([30.0, np.nan, 0.0, 180.0, 30.0])
    stats = integrate_readings(
        m, poses, np.full(5, 2.0), fov, np.full(5, 0.15), np.full(5, 10.0), SonarModel()
    )
    assert (stats.used, stats.max_range, stats.invalid) == (1, 0, 4)
    assert (m.logodds != 0).any() and np.isfinite(m.logodds).all()


def test_clamping_keeps_every_cell_changeable() -> None:
    m = LogOddsMap(SPEC, clamp_min=0.1, clamp_max=0.9)
    angles, ranges = wall_scan()
    for _ in range(50):
        integrate_scan(m, (0.0, 0.0, 0.0), angles, ranges, 0.05, 8.0, LaserModel())
    assert m.logodds.max() == pytest.approx(logit(0.9))
    assert m.logodds.min() == pytest.approx(logit(0.1))


def sonar_once(
    r: float, model: SonarModel | None = None, pose: tuple = (0.0, 0.0, 0.0), mark: bool = True
) -> LogOddsMap:
    m = LogOddsMap(SPEC)
    integrate_readings(
        m,
        np.array([pose]),
        np.array([r]),
        np.array([math.radians(30.0)]),
        np.array([0.15]),
        np.array([10.0]),
        model or SonarModel(),
        np.array([mark]),
    )
    return m


def test_sonar_cone_follows_elfes() -> None:
    model = SonarModel(beam_width_deg=30.0, range_noise_abs=0.05, range_noise_rel=0.0)
    m = sonar_once(2.0, model)
    lo, lf = logit(model.p_occ), logit(model.p_free)
    # the arc at r on the axis: O_r(R) E_a(0) = 1 at the cell centre nearest R
    r_axis, c_axis = cell(2.0, 0.0)
    x_c, y_c = SPEC.cell_to_world(r_axis, c_axis)
    o_r = 1 - ((math.hypot(x_c, y_c) - 2.0) / 0.05) ** 2
    e_a0 = 1 - (math.atan2(y_c, x_c) / math.radians(15.0)) ** 2
    assert m.logodds[r_axis, c_axis] == pytest.approx(lo * o_r * e_a0, rel=1e-5)
    # free on the axis at 1 m: E_r = 1 - ((d - Rmin) / (R - eps - Rmin))^2
    r1, c1 = cell(1.0, 0.0)
    x1, y1 = SPEC.cell_to_world(r1, c1)
    d = math.hypot(x1, y1)
    e_r = 1 - ((d - 0.15) / (2.0 - 0.05 - 0.15)) ** 2
    e_a = 1 - (math.atan2(y1, x1) / math.radians(15.0)) ** 2
    assert m.logodds[r1, c1] == pytest.approx(lf * e_r * e_a, rel=1e-5)
    # untouched: beyond R + eps, inside R_min, outside the cone
    assert m.logodds[cell(2.1, 0.0)] == 0
    assert m.logodds[cell(0.1, 0.0)] == 0
    assert m.logodds[cell(1.0, 0.35)] == 0  # 19 degrees off the axis
    assert m.logodds[cell(1.0, 0.22)] < 0  # 12 degrees off the axis
    # symmetric about the axis
    assert m.logodds[cell(1.5, 0.225)] == pytest.approx(m.logodds[cell(1.5, -0.225)], rel=1e-4)


def test_sonar_max_range_policy_and_free_only() -> None:
    assert not sonar_once(10.0).logodds.any()  # ignore
    clear = sonar_once(10.0, SonarModel(max_range_policy="clear", clear_range=1.0)).logodds
    assert clear.min() < 0 and clear.max() == 0
    assert clear[cell(1.2, 0.0)] == 0
    free_only = sonar_once(2.0, mark=False).logodds
    assert free_only.max() == 0 and free_only.min() < 0
    assert not sonar_once(0.1).logodds.any()  # below min range
    assert not sonar_once(float("nan")).logodds.any()


def test_sonar_filter_decisions_against_a_laser_wall() -> None:
    laser = LogOddsMap(SPEC)
    angles = np.radians(np.arange(-40, 41, 0.5))
    integrate_scan(laser, (0.0, 0.0, 0.0), angles, 2.0 / np.cos(angles), 0.05, 8.0, LaserModel())
    f = SonarFilter()
    w = math.radians(27.0)

    def decide(r: float, is_max: bool = False, pose: tuple = (0.0, 0.0, 0.0)) -> int:
        return classify_reading(laser.logodds, SPEC, np.array(pose), r, w, 0.15, 10.0, is_max, f)

    assert decide(2.0) == FREE_ONLY  # agrees with the laser's wall
    assert decide(2.6) == REMOVE  # longer than the laser's wall: specular artefact
    assert decide(10.0, is_max=True) == REMOVE  # dropout where the laser sees a wall
    assert decide(1.0) == KEEP  # shorter than the laser, laser saw the space: low obstacle
    assert decide(1.0, pose=(0.0, 0.0, math.pi)) == UNVERIFIED  # the laser never looked there


@pytest.mark.parametrize(("fov", "step"), [(360.0, 1.0), (360.0, 10.0), (180.0, 1.0)])
def test_a_clockwise_scan_maps_like_the_same_scan_counter_clockwise(
    fov: float, step: float
) -> None:
    """A driver may give angle_increment < 0; a full turn still closes on itself."""
    spec = GridSpec((-4.0, -4.0), 0.05, (160, 160))
    angles = np.radians(np.arange(-fov / 2, fov / 2 - 1e-9 + (step if fov < 360 else 0), step))
    ranges = 2.0 + np.random.default_rng(1).uniform(0.0, 1.0, angles.size)
    maps = []
    for order in (slice(None), slice(None, None, -1)):
        m = LogOddsMap(spec)
        integrate_scan(
            m,
            (0.01, 0.02, 0.3),
            angles[order].copy(),
            ranges[order].copy(),
            0.05,
            8.0,
            LaserModel(),
        )
        maps.append(m.logodds)
    assert np.array_equal(maps[0], maps[1])


ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(ANY_FLOAT, min_size=1, max_size=12),
    ANY_FLOAT,
    ANY_FLOAT,
    ANY_FLOAT,
    ANY_FLOAT,
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
)
def test_any_scan_header_never_raises(
    ranges: list[float],
    angle_min: float,
    step: float,
    range_min: float,
    range_max: float,
    x: float,
    y: float,
) -> None:
    """Whatever a LaserScan's angle_min, angle_increment, range_min and range_max say."""
    import warnings

    from occfuse.types import LaserScan

    with np.errstate(over="ignore"):  # (floats beyond float32 become inf, as on the wire)
        values = np.array(ranges, np.float32)
    scan = LaserScan(0, "laser", angle_min, step, range_min, range_max, values)
    m = LogOddsMap(SPEC)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        stats = integrate_scan(
            m, (x, y, 0.3), scan.angles, scan.ranges, range_min, range_max, LaserModel()
        )
    assert stats.used + stats.max_range + stats.invalid == len(ranges)
    assert np.isfinite(m.logodds).all()


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT), min_size=1, max_size=6
    ),
    st.sampled_from(["ignore", "clear"]),
)
def test_any_sonar_reading_never_raises(readings: list[tuple[float, ...]], policy: str) -> None:
    """Whatever a Range message's range, field of view, min_range and max_range, and its pose."""
    import warnings

    r, fov, rmin, rmax, yaw = (np.array(v, float) for v in zip(*readings, strict=True))
    poses = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw])
    m = LogOddsMap(SPEC)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        stats = integrate_readings(
            m, poses, r, fov, rmin, rmax, SonarModel(max_range_policy=policy)
        )  # type: ignore[arg-type]
    assert stats.used + stats.max_range + stats.invalid == len(readings)
    assert np.isfinite(m.logodds).all()


@settings(max_examples=60, deadline=None)
@given(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, st.booleans())
def test_the_sonar_filter_never_raises(
    r: float, width: float, r_min: float, max_range: float, is_max: bool
) -> None:
    import warnings

    laser = LogOddsMap(SPEC)
    angles, ranges = wall_scan()
    integrate_scan(laser, (0.0, 0.0, 0.0), angles, ranges, 0.05, 8.0, LaserModel())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        decision = classify_reading(
            laser.logodds, SPEC, np.zeros(3), r, width, r_min, max_range, is_max, SonarFilter()
        )
    assert decision in (KEEP, REMOVE, FREE_ONLY, UNVERIFIED)


def test_probability_of_an_extreme_clamp_is_exact_and_quiet() -> None:
    import warnings

    m = LogOddsMap(SPEC, clamp_min=1e-40, clamp_max=0.98)
    m.logodds[0, 0], m.logodds[0, 1] = logit(1e-40), logit(0.98)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = m.probability()
    assert p[0, 0] == 0.0 and p[0, 1] == pytest.approx(0.98) and p[0, 2] == 0.5


# --- the robot's footprint and the sonar's surface-aware free cones ----------------------------


def test_footprint_clears_the_swept_disc_only() -> None:
    from occfuse.core.sensors.footprint import clear_footprint, footprint_mask

    spec = GridSpec((0.0, 0.0), 0.1, (20, 40))
    xy = np.array([[0.5, 1.0], [3.5, 1.0]])
    mask = footprint_mask(spec, xy, 0.2, max_jump=5.0)
    cx = (np.arange(40) + 0.5) * 0.1
    cy = (np.arange(20) + 0.5) * 0.1
    gx, gy = np.meshgrid(cx, cy)
    dist = np.hypot(gx - np.clip(gx, 0.5, 3.5), gy - 1.0)  # to the segment
    expected = dist <= 0.2 + 1e-9
    # samples every half cell: the disc's edge is exact up to the sampling's sagitta
    assert (mask <= expected).all() and (mask >= (dist <= 0.2 - 0.01)).all()
    m = LogOddsMap(spec)
    m.logodds[:] = 2.0
    assert clear_footprint(m, mask) == int(mask.sum())
    assert np.allclose(m.probability()[mask], 0.02, atol=1e-6) and (m.logodds[~mask] == 2).all()
    # a jump (a gap in the log) is not bridged
    far = footprint_mask(spec, np.array([[0.5, 1.0], [3.5, 1.0]]), 0.2, max_jump=1.0)
    assert far[10, 20] == np.False_ and far[10, 5] and far[10, 35]


def test_footprint_window_is_the_trajectorys_part_of_the_mask() -> None:
    """The stage clears the footprint from a window around the trajectory, not a grid-sized
    mask (a 1 cm grid of a long log is tens of MB); the cells are the same."""
    from occfuse.core.sensors.footprint import clear_footprint, footprint_mask, footprint_window

    spec = GridSpec((-8.0, -8.0), 0.01, (2000, 2400))
    xy = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, 2.0], [1.0, 2.5]])
    r0, c0, win = footprint_window(spec, xy, 0.2, max_jump=3.0)
    full = footprint_mask(spec, xy, 0.2, max_jump=3.0)
    assert win.shape[0] < 350 and win.shape[1] < 250  # 2.5 m x 1.5 m and the disc, not 20 x 24 m
    # the truth, by brute force: cell centres within 0.2 m of the path sampled every 1 mm
    from scipy.spatial import cKDTree

    seg = np.diff(xy, axis=0)
    t = np.linspace(0.0, 1.0, 3001)[:, None, None]
    samples = (xy[:-1] + t * seg).reshape(-1, 2)
    rows, cols = np.mgrid[0 : spec.shape[0], 0 : spec.shape[1]]
    near = (np.abs(rows * 0.01 - 8.0 - 1.25) < 1.6) & (np.abs(cols * 0.01 - 8.0 - 0.75) < 1.1)
    centres = np.c_[cols[near] * 0.01 - 7.995, rows[near] * 0.01 - 7.995]
    dist, _ = cKDTree(samples).query(centres)
    truth = np.zeros(spec.shape, bool)
    truth[rows[near][dist <= 0.2 - 1e-3], cols[near][dist <= 0.2 - 1e-3]] = True
    sure = np.zeros(spec.shape, bool)  # cells clearly outside: more than 0.2 m + 1 mm away
    sure[rows[near][dist > 0.2 + 1e-3], cols[near][dist > 0.2 + 1e-3]] = True
    assert full[truth].all() and not full[sure].any() and not full[~near].any()
    assert (full[r0 : r0 + win.shape[0], c0 : c0 + win.shape[1]] == win).all()
    assert int(win.sum()) == int(full.sum())  # nothing of the mask outside the window
    m = LogOddsMap(spec)
    assert clear_footprint(m, win, r0, c0) == int(full.sum())
    assert ((m.logodds < 0) == full).all()
    # nothing finite or nothing on the grid: an empty window, nothing cleared
    assert footprint_window(spec, np.array([[np.nan, 0.0]]), 0.2)[2].size == 0
    assert footprint_window(spec, np.array([[50.0, 50.0]]), 0.2)[2].size == 0


def test_sonar_free_cone_respects_a_surface_already_in_the_grid() -> None:
    wall_col = SPEC.world_to_cell(np.array([1.0]), np.array([0.0]))
    r, c = int(wall_col[0][0]), int(wall_col[1][0])
    results = {}
    for surfaces in (False, True):
        m = LogOddsMap(SPEC)
        m.logodds[r, c] = 3.0  # a laser wall 1 m ahead, which the sonar's reading crosses
        integrate_readings(
            m,
            np.array([[0.0, 0.0, 0.0]]),
            np.array([2.0]),
            np.array([math.radians(27)]),
            np.array([0.15]),
            np.array([10.0]),
            SonarModel(),
            None,
            surfaces,
        )
        results[surfaces] = float(m.logodds[r, c])
    assert results[False] < 3.0  # Elfes: the free cone lowers the wall
    # it hardly speaks against it: its share is 2·(1 - P) = 0.095 of Elfes' at P = 0.953
    assert 3.0 - results[True] == pytest.approx(0.095 * (3.0 - results[False]), rel=0.01)


@pytest.mark.parametrize(
    ("range_min", "range_max", "used"),
    [
        (0.05, 0.0, 2),
        (0.05, -1.0, 2),
        (0.0, 0.0, 2),
        (float("nan"), 8.0, 0),
        (0.05, float("nan"), 0),
    ],
)
def test_a_laser_header_that_bounds_nothing_or_is_corrupt(
    range_min: float, range_max: float, used: int
) -> None:
    """An unset (non-positive) range_max bounds nothing; a NaN bound invalidates the scan,
    its +inf beams included, as a NaN bound does a sonar reading."""
    m = LogOddsMap(SPEC)
    angles = np.radians([0.0, 5.0, 10.0])
    ranges = np.array([2.0, 3.0, np.inf])
    stats = integrate_scan(m, (0.0, 0.0, 0.0), angles, ranges, range_min, range_max, LaserModel())
    assert (stats.used, stats.max_range, stats.invalid) == ((used, 1, 0) if used else (0, 0, 3))
    assert (m.logodds[cell(2.0, 0.0)] > 0) == bool(used)
    assert bool(m.logodds.any()) == bool(used)


def test_a_sonar_header_that_bounds_nothing_or_is_corrupt() -> None:
    def stats(max_range: float, min_range: float = 0.15) -> tuple[int, int, int]:
        m = LogOddsMap(SPEC)
        s = integrate_readings(
            m,
            np.array([[0.0, 0.0, 0.0]]),
            np.array([2.0]),
            np.array([math.radians(30.0)]),
            np.array([min_range]),
            np.array([max_range]),
            SonarModel(),
        )
        assert bool(m.logodds.any()) == bool(s.used)
        return s.used, s.max_range, s.invalid

    assert stats(10.0) == (1, 0, 0)
    assert stats(0.0) == (1, 0, 0)  # unset: bounds nothing
    assert stats(float("nan")) == (0, 0, 1)  # corrupt, as for the laser
    assert stats(10.0, float("nan")) == (0, 0, 1)
