"""The TF buffer: chains up and down the tree, interpolation, refusal outside the buffer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from occfuse.core.tf import TfTree, compose_arrays, invert_arrays
from occfuse.io.log_writer import yaw_quaternion
from occfuse.types import Transform, quaternion_yaw


def _q(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def _tree(seed: int) -> TfTree:
    """map -> odom (1 Hz) -> base (20 Hz) -> laser (static); map -> marker (static)."""
    rng = np.random.default_rng(seed)
    trs = [
        Transform(0, "base", "laser", (0.2, -0.1, 0.0), _q(0.3), True),
        Transform(0, "map", "marker", (4.0, 1.0, 0.0), _q(-1.0), True),
    ]
    for i in range(40):
        x, y, a = rng.normal(size=3)
        trs.append(Transform(i * 50_000_000, "odom", "base", (x, y, 0.0), _q(3 * a), False))
    for i in range(3):
        x, y, a = rng.normal(size=3)
        trs.append(Transform(i * 1_000_000_000, "map", "odom", (x, y, 0.0), _q(3 * a), False))
    return TfTree.from_transforms(trs)


@settings(max_examples=30, deadline=None)
@given(
    st.integers(0, 1000), st.lists(st.integers(-(10**8), 2_100_000_000), min_size=1, max_size=20)
)
def test_one_stamp_lookups_are_the_vectorised_ones(seed: int, stamps: list[int]) -> None:
    tree = _tree(seed)
    for target, source in (("map", "laser"), ("laser", "map"), ("marker", "laser")):
        poses, valid = tree.lookup(target, source, np.array(stamps, np.int64))
        for k, t in enumerate(stamps):
            one = tree.lookup_one(target, source, t)
            assert (one is not None) == bool(valid[k])
            if one is not None:
                assert np.allclose(one[:2], poses[k, :2], atol=1e-9)
                assert abs(math.remainder(one[2] - poses[k, 2], 2 * math.pi)) < 1e-9


def test_a_chain_and_its_reverse_compose_to_the_identity() -> None:
    tree = _tree(3)
    stamps = np.arange(0, 1_950_000_000, 10_000_000)
    there, ok = tree.lookup("marker", "laser", stamps)
    back, ok2 = tree.lookup("laser", "marker", stamps)
    assert ok.all() and ok2.all()
    ident = compose_arrays(there, back)
    assert np.allclose(ident, 0.0, atol=1e-9)
    assert np.allclose(compose_arrays(there, invert_arrays(there)), 0.0, atol=1e-9)


def test_a_transform_that_never_changes_on_tf_is_static() -> None:
    trs = [Transform(t, "base", "laser", (0.1, 0.0, 0.2), _q(0.0), False) for t in range(5)]
    tree = TfTree.from_transforms(trs)
    assert tree.edges["laser"].static
    assert tree.static_pose("base", "laser") == (0.1, 0.0, 0.0)


def test_a_3d_static_chain_composes_translation_and_rotation() -> None:
    from occfuse.core.frames import quat_multiply, static_chain_3d

    def qz(yaw: float) -> tuple[float, float, float, float]:
        return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))

    link = Transform(0, "base_link", "camera_link", (0.1, 0.2, 0.7), qz(math.pi / 2), True)
    pitch = (0.0, math.sin(0.25), 0.0, math.cos(0.25))  # 0.5 rad about y
    optical = Transform(0, "camera_link", "camera", (0.05, 0.0, 0.0), pitch, True)
    static = {"camera_link": link, "camera": optical}
    chain = static_chain_3d(static, "base_link", "camera")
    assert chain is not None
    (x, y, z), q = chain
    # camera_link is turned 90 degrees left: its x axis is base_link's y
    assert np.allclose((x, y, z), (0.1, 0.25, 0.7))
    assert np.allclose(q, quat_multiply(qz(math.pi / 2), pitch))
    assert static_chain_3d(static, "map", "camera") is None


@pytest.mark.parametrize("k", [1.0, 1e-3, 0.5, 1.1, 2.0, 1e3])
@pytest.mark.parametrize("yaw_deg", [-170.0, -90.0, 0.0, 30.0, 90.0, 179.0])
def test_quaternion_yaw_is_the_same_for_any_length(k: float, yaw_deg: float) -> None:
    q = tuple(k * v for v in yaw_quaternion(math.radians(yaw_deg)))
    assert math.degrees(quaternion_yaw(q)) == pytest.approx(yaw_deg, abs=1e-9)  # type: ignore[arg-type]


def test_quaternion_yaw_of_no_rotation_is_nan_and_of_a_tilted_one_its_heading() -> None:
    assert math.isnan(quaternion_yaw((0.0, 0.0, 0.0, 0.0)))
    assert math.isnan(quaternion_yaw((0.0, 0.0, math.nan, 1.0)))
    # yaw 90 then roll 180 (x axis still along +y): the heading stays 90
    c = math.sqrt(0.5)
    assert math.degrees(quaternion_yaw((c, c, 0.0, 0.0))) == pytest.approx(90.0)
    assert math.degrees(quaternion_yaw((0.0, 0.0, 1.0, 1.0))) == pytest.approx(90.0)
