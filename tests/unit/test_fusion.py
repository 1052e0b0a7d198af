"""Fusion rules (occfuse.core.fusion) on hand-computed cells, their properties, and the
method table and grid alignment of occfuse.core.fusion."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from occfuse.config import parse_section
from occfuse.core.fusion.combine import common_spec, fuse_grids
from occfuse.core.fusion.methods import METHODS, FusionSection, Source, parse_sensors, sources_for
from occfuse.core.fusion.params import DEFAULT_THRESHOLD
from occfuse.core.fusion.rules import (
    FUSION_RULES,
    bayes,
    fuse,
    modify,
    neighbourhood_max,
    occfuse_evidence,
    two_grid,
    two_grid_acc,
)
from occfuse.core.grid import Grid, GridSpec
from occfuse.errors import ConfigError, GridError, UsageError

T = 0.8  # the hand-computed cells below use T = 0.8: (2T - 1) = 0.6 keeps the numbers short


def cells(*values: float) -> np.ndarray:
    """A 1 x n grid of the given probabilities."""
    return np.array([values], dtype=np.float64)


# --- eq. 18: the modification -----------------------------------------------------------------


def test_modify_hand_computed() -> None:
    got = modify(cells(0.0, 0.3, 0.5, 0.65, 0.79, 0.8, 0.81, 1.0), T)
    # (P + T - 1) / (2T - 1) on [0.5, T]: 0.65 -> 0.45 / 0.6 = 0.75, 0.79 -> 0.59 / 0.6
    want = cells(0.0, 0.3, 0.5, 0.75, 0.59 / 0.6, 1.0, 1.0, 1.0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_modify_is_continuous_and_monotonic_at_the_threshold() -> None:
    below, at, above = modify(cells(T - 1e-9, T, T + 1e-9), T)[0]
    assert below == pytest.approx(1.0, abs=1e-8) and at == 1.0 and above == 1.0
    p = np.linspace(0.0, 1.0, 1001)
    assert np.all(np.diff(modify(p, T)) >= 0)


def test_threshold_outside_its_range_is_a_usage_error() -> None:
    for bad in (0.5, 0.3, 1.01):
        with pytest.raises(UsageError, match="threshold"):
            modify(cells(0.6), bad)
    with pytest.raises(UsageError, match="acc"):
        neighbourhood_max(cells(0.6), -1)


# --- eq. 19: Bayes ----------------------------------------------------------------------------


def test_bayes_hand_computed() -> None:
    got = bayes(
        cells(0.8, 0.5, 0.7, 0.0, 1.0, 1.0, 0.0, 0.02),
        cells(0.6, 0.3, 0.3, 0.3, 0.3, 0.0, 0.0, 0.98),
    )
    # 0.48 / (0.48 + 0.08); 0.5 is the identity; 0.21 / (0.21 + 0.21) = 0.5; 0 and 1 absorb;
    # 1 . 0 = 0/0 is taken as 1 (occupied wins); 0.02 and 0.98 cancel
    want = cells(0.48 / 0.56, 0.3, 0.5, 0.0, 1.0, 1.0, 0.0, 0.5)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_two_grid_hand_computed() -> None:
    g1 = cells(0.65, 0.85, 0.5, 0.0, 0.79, 0.8, 0.4)
    g2 = cells(0.3, 0.01, 0.5, 1.0, 0.2, 0.0, 0.4)
    got = two_grid([g1, g2], threshold=T)
    # 0.65 -> 0.75: 0.225 / (0.225 + 0.175); 0.85 > T -> 1 beats 0.01; unknown stays unknown;
    # P1 = 0, P2 = 1 -> 1; 0.79 -> 0.98333 with 0.2; T itself -> 1 beats 0; 0.4 and 0.4 agree
    m = 0.59 / 0.6
    want = cells(
        0.5625, 1.0, 0.5, 1.0, m * 0.2 / (m * 0.2 + (1 - m) * 0.8), 1.0, 0.16 / (0.16 + 0.36)
    )
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
    assert got.dtype == np.float32


def test_two_grid_of_three_is_the_fold() -> None:
    g = [cells(0.6, 0.9, 0.3), cells(0.7, 0.1, 0.2), cells(0.45, 0.0, 0.6)]
    m = [modify(x, T) for x in g]
    num = m[0] * m[1] * m[2]
    with np.errstate(invalid="ignore"):
        want = num / (num + (1 - m[0]) * (1 - m[1]) * (1 - m[2]))
    want[0, 1] = 1.0  # 0.9 > T ends occupied even against a certain 0
    np.testing.assert_allclose(two_grid(g, threshold=T), want, atol=1e-6)


# --- eq. 20-21: different precision -----------------------------------------------------------


def test_neighbourhood_max_window() -> None:
    p = np.full((5, 7), 0.2)
    p[2, 3] = 0.9
    got = neighbourhood_max(p, 1)
    assert np.all(got[1:4, 2:5] == 0.9)
    assert got[0, 3] == 0.2 and got[2, 0] == 0.2  # the window is cut at the border
    np.testing.assert_array_equal(neighbourhood_max(p, 0), p)


def test_two_grid_acc_hand_computed() -> None:
    sonar = np.full((5, 5), 0.3)
    sonar[2, 2] = 0.9  # an obstacle: its 3 x 3 window (acc = 1) fuses by Bayes
    laser = np.full((5, 5), 0.2)
    laser[2, 3] = 0.7  # inside the window: modified to 0.8333, Bayes with 0.3
    laser[0, 0] = 0.7  # outside: the laser's own value, unmodified
    got = two_grid_acc([sonar, laser], threshold=T, acc=1)
    m = 0.5 / 0.6
    assert got[2, 2] == 1.0  # 0.9 > T
    assert got[2, 3] == pytest.approx(0.3 * m / (0.3 * m + 0.7 * (1 - m)), abs=1e-6)
    assert got[1, 1] == pytest.approx(0.06 / (0.06 + 0.56), abs=1e-6)  # 0.3 with 0.2
    assert got[0, 0] == pytest.approx(0.7, abs=1e-6)
    assert got[4, 4] == pytest.approx(0.2, abs=1e-6)  # the sonar's 0.3 is cancelled


def test_two_grid_acc_threshold_boundary() -> None:
    laser = cells(0.2, 0.2, 0.2)
    at = two_grid_acc([cells(0.3, T, 0.3), laser], threshold=T, acc=0)
    above = two_grid_acc([cells(0.3, T + 1e-6, 0.3), laser], threshold=T, acc=0)
    assert at[0, 1] == pytest.approx(0.2)  # P_neigh = T is not > T: the laser's value
    assert above[0, 1] == 1.0


def test_two_grid_acc_of_three_folds_left_to_right() -> None:
    rng = np.random.default_rng(3)
    g = [rng.uniform(0, 1, (6, 6)) for _ in range(3)]
    want = two_grid_acc([two_grid_acc(g[:2], threshold=T, acc=1), g[2]], threshold=T, acc=1)
    np.testing.assert_allclose(two_grid_acc(g, threshold=T, acc=1), want, atol=1e-6)
    with pytest.raises(UsageError, match="at least 2"):
        two_grid_acc(g[:1], threshold=T, acc=1)


def test_two_grid_acc_is_not_symmetric_and_why() -> None:
    """The less accurate grid counts only near its own obstacles.

    A sonar that saw free space (0.2) but no obstacle, fused with a laser that saw nothing:
    in the paper's order (sonar first) the sonar's free evidence is cancelled everywhere and
    the result is the laser's unknown; swapped, the "accurate" sonar's 0.2 is kept as is.
    """
    free_sonar, blind_laser = np.full((4, 4), 0.2), np.full((4, 4), 0.5)
    assert np.all(two_grid_acc([free_sonar, blind_laser], threshold=T, acc=1) == 0.5)
    assert np.allclose(two_grid_acc([blind_laser, free_sonar], threshold=T, acc=1), 0.2)


# --- occfuse-evidence --------------------------------------------------------------------------


def test_occfuse_evidence_hand_computed() -> None:
    sonar = np.full((5, 9), 0.3)
    laser = np.full((5, 9), 0.02)
    laser[2, 1] = 0.98  # a wall cell the laser sees
    sonar[2, 2] = 0.95  # its blurred sonar echo, within acc: explained, the laser's 0.02 wins
    sonar[2, 5] = 0.95  # a sonar-only obstacle above T_s: the laser cannot clear it
    sonar[2, 7] = 0.85  # weaker sonar-only evidence: stretched over [0.5, T_s], outvoted
    got = occfuse_evidence([sonar, laser], threshold=T, acc=1, evidence_threshold=0.9)
    assert got[2, 1] == 1.0
    assert got[2, 2] == pytest.approx(0.02, abs=1e-6)
    assert got[2, 5] == 1.0
    m = (0.85 + 0.9 - 1) / 0.8
    assert got[2, 7] == pytest.approx(m * 0.02 / (m * 0.02 + (1 - m) * 0.98), abs=1e-6)
    assert got[0, 7] == pytest.approx(0.3 * 0.02 / (0.3 * 0.02 + 0.7 * 0.98), abs=1e-6)
    # T_s below T is raised to T
    low = occfuse_evidence([sonar, laser], threshold=T, acc=1, evidence_threshold=0.6)
    np.testing.assert_array_equal(
        low, occfuse_evidence([sonar, laser], threshold=T, acc=1, evidence_threshold=T)
    )


def test_occfuse_evidence_with_an_unknown_sonar_is_the_laser_near_its_obstacles() -> None:
    """Unknown sonar: two-grid of camera and laser away from the laser's obstacles, the
    (modified) laser within ``acc`` of them (the camera's blur there is dropped)."""
    rng = np.random.default_rng(5)
    laser, camera = rng.uniform(0, 1, (8, 8)), rng.uniform(0, 1, (8, 8))
    unknown = np.full((8, 8), 0.5)
    near = neighbourhood_max(laser, 1) > T
    np.testing.assert_allclose(
        occfuse_evidence([unknown, camera, laser], threshold=T, acc=1),
        np.where(near, modify(laser, T), two_grid([camera, laser], threshold=T)),
        atol=1e-6,
    )


def test_occfuse_evidence_a_floor_camera_clears_what_it_sees_as_floor() -> None:
    """A strong sonar obstacle where a floor camera holds the floor free, away from the
    camera's own obstacles, is cleared; near them (its depth blur), or with a precise grid that
    does not see the floor (the laser), it stays."""
    sonar = np.full((5, 9), 0.3)
    camera = np.full((5, 9), 0.02)
    camera[2, 1] = 0.98  # an obstacle the camera sees
    sonar[2, 2] = 0.95  # within acc of it: explained, as before
    sonar[2, 5] = 0.95  # a rim arc on floor the camera sees: cleared
    sonar[2, 7] = 0.95  # ... unless the camera's free evidence is weak
    camera[2, 7] = 0.3
    plain = occfuse_evidence([sonar, camera], threshold=T, acc=1, evidence_threshold=0.9)
    seen = occfuse_evidence(
        [sonar, camera], threshold=T, acc=1, evidence_threshold=0.9, sees_floor=[False, True]
    )
    assert plain[2, 5] == 1.0 and plain[2, 7] == 1.0
    assert seen[2, 5] == pytest.approx(0.02, abs=1e-6)  # the camera alone
    assert seen[2, 7] == 1.0
    mask = np.ones((5, 9), bool)
    mask[2, 5] = False
    np.testing.assert_array_equal(seen[mask], plain[mask])
    np.testing.assert_array_equal(
        occfuse_evidence([sonar, camera], threshold=T, acc=1, sees_floor=[False, False]),
        occfuse_evidence([sonar, camera], threshold=T, acc=1),
    )
    with pytest.raises(UsageError, match="sees_floor"):
        occfuse_evidence([sonar, camera], sees_floor=[True])


# --- properties ---------------------------------------------------------------------------------

# (as float32 values: hypothesis refuses array elements the dtype cannot hold exactly)
special = st.sampled_from(
    [float(np.float32(v)) for v in (0.0, 1.0, 0.5, DEFAULT_THRESHOLD, T, 0.02, 0.98)]
)
prob = st.one_of(special, st.floats(0.0, 1.0, allow_nan=False, width=32))
grid_st = arrays(np.float32, (4, 5), elements=prob)
threshold_st = st.floats(0.51, 1.0)


@settings(max_examples=60, deadline=None)
@given(grid_st, grid_st, grid_st, threshold_st, st.integers(0, 2))
def test_every_rule_stays_in_unit_interval(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, t: float, acc: int
) -> None:
    for name, rule in FUSION_RULES.items():
        for grids in ([a, b], [a, b, c]):
            out = rule(grids, threshold=t, acc=acc)
            assert out.shape == a.shape and out.dtype == np.float32, name
            assert np.all(np.isfinite(out)) and np.all((out >= 0) & (out <= 1)), name


@settings(max_examples=60, deadline=None)
@given(grid_st, grid_st, threshold_st)
def test_an_unknown_grid_changes_nothing_for_the_bayes_rules(
    a: np.ndarray, b: np.ndarray, t: float
) -> None:
    unknown = np.full(a.shape, 0.5, np.float32)
    np.testing.assert_array_equal(bayes(a, unknown), a.astype(np.float64))
    np.testing.assert_allclose(
        two_grid([a, b, unknown], threshold=t), two_grid([a, b], threshold=t), atol=1e-6
    )
    np.testing.assert_allclose(
        two_grid([unknown, a], threshold=t), two_grid([a], threshold=t), atol=1e-6
    )
    # two-grid-acc: an unknown less accurate grid leaves the accurate one exactly as it is
    np.testing.assert_array_equal(two_grid_acc([unknown, b], threshold=t, acc=1), b)


@settings(max_examples=60, deadline=None)
@given(grid_st, grid_st, grid_st, threshold_st)
def test_two_grid_is_symmetric(a: np.ndarray, b: np.ndarray, c: np.ndarray, t: float) -> None:
    ref = two_grid([a, b, c], threshold=t)
    for perm in itertools.permutations([a, b, c]):
        np.testing.assert_allclose(two_grid(list(perm), threshold=t), ref, atol=1e-6)
    np.testing.assert_allclose(
        two_grid([a, b], threshold=t), two_grid([b, a], threshold=t), atol=1e-7
    )


@settings(max_examples=60, deadline=None)
@given(grid_st, grid_st, threshold_st)
def test_occupied_above_t_ends_occupied(a: np.ndarray, b: np.ndarray, t: float) -> None:
    out = two_grid([a, b], threshold=t)
    assert np.all(out[(a > t) | (b > t)] == 1.0)


def test_rule_errors() -> None:
    with pytest.raises(UsageError, match="one shape"):
        two_grid([np.zeros((2, 2)), np.zeros((3, 2))], threshold=T)
    with pytest.raises(UsageError, match="unknown fusion rule"):
        fuse([np.zeros((2, 2))] * 2, "max")
    np.testing.assert_array_equal(
        fuse([cells(0.9), cells(0.1)], "two-grid", threshold=T), cells(1.0)
    )


# --- the method table -------------------------------------------------------------------------


def test_method_table_names_and_rules() -> None:
    assert list(METHODS) == [
        "one-grid",
        "one-grid-filtered",
        "two-grid",
        "two-grid-acc",
        "two-grid-filtered",
        "two-grid-filtered-acc",
        "occfuse-evidence",
    ]
    for m in METHODS.values():
        assert m.rule is None or m.rule in FUSION_RULES


def test_sources_per_method() -> None:
    sl = "sonar,laser"
    assert sources_for(METHODS["one-grid"], sl) == [Source(("sonar", "laser"), False)]
    assert sources_for(METHODS["one-grid-filtered"], sl) == [Source(("sonar", "laser"), True)]
    assert sources_for(METHODS["two-grid-filtered-acc"], "laser,sonar") == [
        Source(("sonar",), True),
        Source(("laser",), False),
    ]
    # least to most accurate, whatever order they were given in
    assert [s.name for s in sources_for(METHODS["two-grid"], "laser,camera,sonar")] == [
        "sonar",
        "camera",
        "laser",
    ]
    # occfuse-evidence filters the sonar only when the laser is there to filter it
    assert [s.name for s in sources_for(METHODS["occfuse-evidence"], sl)] == [
        "sonar-filtered",
        "laser",
    ]
    assert [s.name for s in sources_for(METHODS["occfuse-evidence"], "camera,sonar")] == [
        "sonar",
        "camera",
    ]
    with pytest.raises(UsageError, match="needs both"):
        sources_for(METHODS["two-grid-filtered"], "camera,sonar")


def test_parse_sensors_errors() -> None:
    assert parse_sensors(" Sonar , laser ") == ("sonar", "laser")
    for bad, msg in (
        ("sonar,lidar", "unknown sensor"),
        ("laser", "at least two"),
        ("sonar,sonar", "twice"),
    ):
        with pytest.raises(UsageError, match=msg):
            parse_sensors(bad)


def test_fusion_config_section() -> None:
    sec = parse_section(FusionSection, {"method": "two-grid", "threshold": 0.7, "acc": 3}, "fusion")
    assert (sec.method, sec.threshold, sec.acc) == ("two-grid", 0.7, 3)
    with pytest.raises(ConfigError, match=r"fusion\.tresh"):
        parse_section(FusionSection, {"tresh": 0.7}, "fusion")
    with pytest.raises(ConfigError, match="not one of"):
        parse_section(FusionSection, {"method": "max"}, "fusion")
    with pytest.raises(ConfigError, match="threshold"):
        parse_section(FusionSection, {"threshold": 0.5}, "fusion")


# --- alignment ----------------------------------------------------------------------------------


def grid(
    origin: tuple[float, float],
    shape: tuple[int, int],
    value: float,
    res: float = 0.05,
    frame: str = "map",
) -> Grid:
    return Grid(np.full(shape, value, np.float32), GridSpec(origin, res, shape), frame)


def test_common_spec_is_the_union_on_the_first_lattice() -> None:
    a = grid((0.0, 0.0), (4, 6), 0.9)
    b = grid((-0.1, 0.15), (5, 3), 0.2)  # 2 cells left, 3 up
    spec = common_spec([a, b], ["a", "b"])
    assert spec.origin_m == pytest.approx((-0.1, 0.0))
    assert spec.shape == (8, 8)
    fused, sources = fuse_grids([a, b], ["a", "b"], "two-grid", {"threshold": T})
    occ = fused.occupancy
    assert occ[0, 0] == 0.5  # neither grid covers it
    assert occ[0, 2] == 1.0  # only a (0.9 > T)
    assert occ[7, 0] == pytest.approx(0.2)  # only b
    assert occ[3, 2] == 1.0  # both: a's 0.9 wins
    assert list(sources) == ["a", "b"] and sources["b"].spec == spec


def test_misaligned_specs_are_an_error_naming_both() -> None:
    a = grid((0.0, 0.0), (4, 4), 0.5)
    for other in (grid((0.025, 0.0), (4, 4), 0.5), grid((0.0, 0.0), (2, 2), 0.5, res=0.1)):
        with pytest.raises(GridError) as err:
            common_spec([a, other], ["a.npz", "b.npz"])
        text = str(err.value)
        assert "b.npz" in text and "a.npz" in text
        assert str(a.spec) in text and str(other.spec) in text
        assert "common spec" in text
    with pytest.raises(GridError, match="frame"):
        common_spec([a, grid((0.0, 0.0), (4, 4), 0.5, frame="odom")], ["a", "b"])
