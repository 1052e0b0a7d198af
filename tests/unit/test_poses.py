"""Pose interpolation at reading stamps, and the refusal of gaps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from occfuse.core.poses import PoseTrack, wrap_angle
from occfuse.errors import PoseLookupError

S = 1_000_000_000


def track() -> PoseTrack:
    t = np.array([0, 100, 200, 300]) * 1_000_000  # 0, 0.1, 0.2, 0.3 s
    return PoseTrack.from_arrays(
        t, [0.0, 1.0, 2.0, 2.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.5, math.pi - 0.1, -math.pi + 0.1]
    )


def test_linear_interpolation_between_poses() -> None:
    poses, valid = track().lookup(np.array([50, 250]) * 1_000_000)
    assert valid.all()
    assert poses[0] == pytest.approx([0.5, 0.0, 0.25])
    assert poses[1][:2] == pytest.approx([2.0, 0.5])


def test_yaw_takes_the_shortest_arc_across_pi() -> None:
    poses, _ = track().lookup(np.array([250 * 1_000_000]))
    # from pi-0.1 to -pi+0.1 the short way is +0.2 through pi: halfway is pi (== -pi)
    assert abs(wrap_angle(poses[0, 2] - math.pi)) < 1e-9


def test_exact_stamps_give_the_stored_pose() -> None:
    tr = track()
    poses, valid = tr.lookup(tr.stamps_ns)
    assert valid.all()
    assert np.allclose(poses[:, :2], tr.xy)
    assert np.allclose(wrap_angle(poses[:, 2] - tr.yaw), 0.0)


def test_gap_is_refused_and_ends_are_held_within_the_gap() -> None:
    t = np.array([0, 1 * S, 3 * S])
    tr = PoseTrack.from_arrays(t, [0, 1, 3], [0, 0, 0], [0, 0, 0])
    q = np.array([int(0.1 * S), int(2 * S), int(3.15 * S), int(3.5 * S), -int(0.1 * S)])
    poses, valid = tr.lookup(q, max_gap_ns=int(0.2 * S))
    assert valid.tolist() == [True, False, True, False, True]
    assert np.isnan(poses[1]).all()
    assert poses[2][0] == pytest.approx(3.0)  # held at the last pose, not extrapolated
    with pytest.raises(PoseLookupError, match=r"no pose within 0\.2 s"):
        tr.at(2 * S, max_gap_ns=int(0.2 * S))


def test_unsorted_and_duplicate_stamps() -> None:
    tr = PoseTrack.from_arrays(
        np.array([200, 0, 100, 100]), [2, 0, 1, 1.5], [0, 0, 0, 0], [0, 0, 0, 0]
    )
    assert tr.stamps_ns.tolist() == [0, 100, 200]
    assert tr.xy[:, 0].tolist() == [0, 1.5, 2]


def test_nan_poses_are_refused() -> None:
    with pytest.raises(PoseLookupError):
        PoseTrack.from_arrays(np.array([0, 1]), [0, np.nan], [0, 0], [0, 0])


@given(
    st.floats(0.0, 1.0), st.floats(-10, 10), st.floats(-10, 10), st.floats(-3, 3), st.floats(-3, 3)
)
def test_interpolation_stays_on_the_segment(
    w: float, x1: float, y1: float, a0: float, a1: float
) -> None:
    tr = PoseTrack.from_arrays(np.array([0, S]), [0.0, x1], [0.0, y1], [a0, a1])
    poses, valid = tr.lookup(np.array([int(w * S)]), max_gap_ns=S)
    assert valid[0]
    ww = int(w * S) / S
    assert poses[0, 0] == pytest.approx(ww * x1, abs=1e-9)
    assert poses[0, 1] == pytest.approx(ww * y1, abs=1e-9)
    d = wrap_angle(a1 - a0)
    assert abs(wrap_angle(poses[0, 2] - (a0 + ww * d))) < 1e-9


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(0, 10**10), st.floats(-50, 50), st.floats(-50, 50), st.floats(-10, 10)
        ),
        min_size=1,
        max_size=30,
    ),
    st.lists(st.integers(-(10**9), 2 * 10**10), min_size=1, max_size=20),
    st.integers(0, 10**9),
)
def test_pose_at_is_lookup_for_one_stamp(
    rows: list[tuple[int, float, float, float]], queries: list[int], gap: int
) -> None:
    t, x, y, yaw = (np.array(v) for v in zip(*rows, strict=True))
    track = PoseTrack.from_arrays(t, x, y, yaw)
    poses, valid = track.lookup(np.array(queries), gap)
    for q, pose, ok in zip(queries, poses, valid, strict=True):
        one = track.pose_at(q, gap)
        if not ok:
            assert one is None
        else:
            assert one is not None and list(one) == pose.tolist()
