"""Tests of occfuse.core.grid: cell geometry, log-odds, the Grid type and align_to."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from occfuse.core import grid as grid_module
from occfuse.core.grid import (
    PROB_CLAMP,
    Grid,
    GridSpec,
    align_to,
    logodds_to_prob,
    prob_to_logodds,
)
from occfuse.errors import GridError, UsageError

origins = st.tuples(st.floats(-100, 100), st.floats(-100, 100))
resolutions = st.floats(0.01, 1.0)
shapes = st.tuples(st.integers(1, 64), st.integers(1, 64))
specs = st.builds(GridSpec, origins, resolutions, shapes)


@st.composite
def grids(draw: st.DrawFn) -> Grid:
    spec = draw(specs)
    occ = draw(hnp.arrays(np.float32, spec.shape, elements=st.floats(0, 1, width=32)))
    return Grid(occ, spec)


def test_core_imports_stay_pure() -> None:
    tree = ast.parse(Path(grid_module.__file__).read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    allowed = {"__future__", "math", "dataclasses", "typing", "numpy", "numpy.typing"}
    assert names <= allowed | {"occfuse.errors"}


# --- GridSpec ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("origin", "resolution", "shape"),
    [
        ((0, 0), 0.0, (2, 2)),
        ((0, 0), -0.1, (2, 2)),
        ((0, 0), math.nan, (2, 2)),
        ((0, 0), math.inf, (2, 2)),
        ((0, 0), "a", (2, 2)),
        ((math.nan, 0), 0.1, (2, 2)),
        ((0, math.inf), 0.1, (2, 2)),
        ((0,), 0.1, (2, 2)),
        ((0, 0), 0.1, (0, 2)),
        ((0, 0), 0.1, (2, -1)),
        ((0, 0), 0.1, (2.0, 2)),
        ((0, 0), 0.1, (True, 2)),
        ((0, 0), 0.1, (2, 2, 2)),
        ((0, 0), 0.1, 4),
        ((0, 0), 1e-300, (2, 2)),  # no unit makes these cells: a file or unit error
        ((0, 0), 9e-7, (2, 2)),
        ((0, 0), 1e300, (2, 2)),
        ((1e16, 0), 0.1, (2, 2)),  # float64 no longer resolves 10 cm there
        ((0, -1e308), 0.1, (2, 2)),
        ((0, 0), 1e4, (2, 200_000)),  # the far corner beyond 1e9 m
    ],
)
def test_spec_rejects_bad_values(origin: object, resolution: object, shape: object) -> None:
    with pytest.raises(GridError):
        GridSpec(origin, resolution, shape)  # type: ignore[arg-type]


def test_spec_limits_are_inclusive() -> None:
    assert GridSpec((0, 0), 1e-6, (2, 2)).resolution_m == 1e-6
    assert GridSpec((-1e9, 0), 1e4, (2, 2)).origin_m == (-1e9, 0.0)
    with pytest.raises(GridError, match="reaches 1e"):
        GridSpec((1e9, 0), 1.0, (2, 2))


def test_spec_coerces_and_measures() -> None:
    spec = GridSpec((np.float32(1.5), 2), np.float64(0.5), (np.int64(4), 6))
    assert spec.origin_m == (1.5, 2.0) and type(spec.origin_m[1]) is float
    assert spec.shape == (4, 6) and type(spec.shape[0]) is int
    assert spec.width_m == 3.0 and spec.height_m == 2.0
    assert spec.extent == (1.5, 2.0, 4.5, 4.0)
    assert "0.5 m" in str(spec) and "4x6" in str(spec)


def test_cell_convention_row_is_y_from_bottom() -> None:
    spec = GridSpec((10.0, 20.0), 1.0, (3, 5))
    row, col = spec.world_to_cell(12.5, 21.0)  # x picks the column, y the row; edges inclusive
    assert (int(row), int(col)) == (1, 2)
    assert spec.world_to_cell(9.999, 19.999) == (-1, -1)
    x, y = spec.cell_to_world(0, 0)
    assert (float(x), float(y)) == (10.5, 20.5)


@given(specs, st.data())
def test_world_to_cell_inverts_cell_to_world(spec: GridSpec, data: st.DataObject) -> None:
    n = data.draw(st.integers(1, 20))
    rows = data.draw(hnp.arrays(np.int64, n, elements=st.integers(-5, spec.shape[0] + 5)))
    cols = data.draw(hnp.arrays(np.int64, n, elements=st.integers(-5, spec.shape[1] + 5)))
    x, y = spec.cell_to_world(rows, cols)
    back_r, back_c = spec.world_to_cell(x, y)
    assert back_r.dtype == np.int64
    np.testing.assert_array_equal(back_r, rows)
    np.testing.assert_array_equal(back_c, cols)


@given(specs, st.floats(0.01, 0.99), st.floats(0.01, 0.99))
def test_points_inside_a_cell_map_to_it(spec: GridSpec, fx: float, fy: float) -> None:
    rows, cols = np.indices(spec.shape)
    ox, oy = spec.origin_m
    x = ox + (cols + fx) * spec.resolution_m
    y = oy + (rows + fy) * spec.resolution_m
    r, c = spec.world_to_cell(x, y)
    np.testing.assert_array_equal(r, rows)
    np.testing.assert_array_equal(c, cols)
    assert spec.contains(r, c).all()


def test_contains() -> None:
    spec = GridSpec((0, 0), 1.0, (2, 3))
    mask = spec.contains(np.array([-1, 0, 1, 2, 0, 0]), np.array([0, 0, 2, 0, 3, -1]))
    assert mask.tolist() == [False, True, True, False, False, False]


def test_from_bounds() -> None:
    spec = GridSpec.from_bounds(0.0, 0.0, 1.0, 1.0, 0.1)
    assert spec.shape == (10, 10) and spec.origin_m == (0.0, 0.0)
    spec = GridSpec.from_bounds(-1.0, 2.0, 1.05, 2.5, 0.1)
    assert spec.shape == (5, 21)
    _, _, x1, y1 = spec.extent
    assert x1 >= 1.05 and y1 >= 2.5
    with pytest.raises(GridError):
        GridSpec.from_bounds(0, 0, 0, 1, 0.1)
    with pytest.raises(GridError):
        GridSpec.from_bounds(0, 0, 1, 1, 0.0)


@given(specs, st.integers(-50, 50), st.integers(-50, 50))
def test_aligned_with(spec: GridSpec, dr: int, dc: int) -> None:
    ox, oy = spec.origin_m
    res = spec.resolution_m
    shifted = GridSpec((ox + dc * res, oy + dr * res), res, (3, 7))
    assert spec.aligned_with(shifted) and shifted.aligned_with(spec)
    assert spec.cell_offset(shifted) == (dr, dc)
    half = GridSpec((ox + (dc + 0.5) * res, oy), res, spec.shape)
    assert not spec.aligned_with(half)
    assert not spec.aligned_with(GridSpec(spec.origin_m, res * 1.01, spec.shape))


# --- log-odds ---------------------------------------------------------------------------------


@given(st.floats(0, 1), st.floats(1e-6, 0.49))
def test_logodds_round_trip(p: float, clamp: float) -> None:
    back = logodds_to_prob(prob_to_logodds(p, clamp), clamp)
    assert back == pytest.approx(min(max(p, clamp), 1 - clamp), rel=1e-9, abs=1e-12)


def test_logodds_clamping() -> None:
    limit = math.log((1 - PROB_CLAMP) / PROB_CLAMP)
    assert limit == pytest.approx(6.9067547786)
    lo = prob_to_logodds(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(lo, [-limit, 0.0, limit])
    p = logodds_to_prob(np.array([-1e9, 0.0, 1e9]))
    np.testing.assert_allclose(p, [PROB_CLAMP, 0.5, 1 - PROB_CLAMP])
    assert float(prob_to_logodds(1.0, clamp=0.1)) == pytest.approx(math.log(9))
    assert float(logodds_to_prob(100.0, clamp=0.1)) == pytest.approx(0.9)


def test_logodds_dtypes() -> None:
    assert prob_to_logodds(np.array([0.2], np.float32)).dtype == np.float32
    assert logodds_to_prob(np.array([0.2], np.float32)).dtype == np.float32
    assert prob_to_logodds(0.2).dtype == np.float64
    assert prob_to_logodds([0, 1]).dtype == np.float64


@pytest.mark.parametrize("clamp", [0.0, 0.5, -0.1, 1.0])
def test_logodds_rejects_bad_clamp(clamp: float) -> None:
    with pytest.raises(UsageError):
        prob_to_logodds(0.3, clamp)
    with pytest.raises(UsageError):
        logodds_to_prob(0.3, clamp)


# --- Grid -------------------------------------------------------------------------------------


def test_grid_coerces_dtype_and_unknown() -> None:
    spec = GridSpec((0, 0), 0.5, (2, 3))
    grid = Grid(np.full((2, 3), 0.25), spec)
    assert grid.occupancy.dtype == np.float32
    assert grid.frame_id == "map" and grid.meta == {}
    unknown = Grid.unknown(spec, frame_id="odom")
    assert unknown.occupancy.dtype == np.float32 and (unknown.occupancy == 0.5).all()
    assert unknown.frame_id == "odom"


@pytest.mark.parametrize(
    ("occupancy", "words"),
    [
        (np.full((2, 3), np.nan), "NaN"),
        (np.full((2, 3), np.inf), "NaN or infinite"),
        (np.full((2, 3), 1.5), "outside [0, 1]"),
        (np.full((2, 3), -0.01), "outside [0, 1]"),
        (np.full((3, 2), 0.5), "does not match"),
        (np.full((2, 3), "x"), "numeric"),
    ],
)
def test_grid_rejects_bad_occupancy(occupancy: np.ndarray, words: str) -> None:
    with pytest.raises(GridError, match=words.replace("[", r"\[").replace("]", r"\]")):
        Grid(occupancy, GridSpec((0, 0), 0.5, (2, 3)))


def test_grid_reports_first_bad_cell() -> None:
    occ = np.zeros((2, 3))
    occ[1, 2] = np.nan
    with pytest.raises(GridError, match=r"1 cell\(s\), first at \[1, 2\]"):
        Grid(occ, GridSpec((0, 0), 0.5, (2, 3)))


def test_grid_rejects_bad_frame_and_meta() -> None:
    spec = GridSpec((0, 0), 0.5, (1, 1))
    with pytest.raises(GridError):
        Grid(np.zeros((1, 1)), spec, frame_id="")
    with pytest.raises(GridError):
        Grid(np.zeros((1, 1)), spec, meta=[])  # type: ignore[arg-type]
    with pytest.raises(GridError):
        Grid(np.zeros((1, 1)), (0, 0))  # type: ignore[arg-type]


# --- align_to ---------------------------------------------------------------------------------


@settings(max_examples=200)
@given(grids(), st.integers(-70, 70), st.integers(-70, 70), shapes)
def test_align_to_crops_and_pads(grid: Grid, dr: int, dc: int, shape: tuple[int, int]) -> None:
    ox, oy = grid.spec.origin_m
    res = grid.spec.resolution_m
    target = GridSpec((ox - dc * res, oy - dr * res), res, shape)  # grid's (0,0) at (dr, dc)
    out = align_to(grid, target)
    assert out.spec == target and out.occupancy.dtype == np.float32
    rows, cols = np.indices(shape)
    src_r, src_c = rows - dr, cols - dc
    inside = grid.spec.contains(src_r, src_c)
    expected = np.full(shape, 0.5, np.float32)
    expected[inside] = grid.occupancy[src_r[inside], src_c[inside]]
    np.testing.assert_array_equal(out.occupancy, expected)


def test_align_to_identity_keeps_frame_and_meta() -> None:
    spec = GridSpec((1, 2), 0.1, (3, 4))
    grid = Grid(np.linspace(0, 1, 12).reshape(3, 4), spec, "odom", {"k": 1})
    out = align_to(grid, spec)
    np.testing.assert_array_equal(out.occupancy, grid.occupancy)
    assert out.frame_id == "odom" and out.meta == {"k": 1} and out.meta is not grid.meta


@pytest.mark.parametrize(
    "target",
    [
        GridSpec((0.05, 0.0), 0.1, (4, 4)),  # half a cell off
        GridSpec((0.0, 0.0), 0.2, (4, 4)),  # another resolution
    ],
)
def test_align_to_rejects_misaligned(target: GridSpec) -> None:
    grid = Grid.unknown(GridSpec((0.0, 0.0), 0.1, (4, 4)))
    with pytest.raises(GridError) as info:
        align_to(grid, target)
    message = str(info.value)
    assert str(grid.spec) in message and str(target) in message
    assert "same resolution" in message and "origin" in message


def test_a_point_on_a_cell_border_lies_in_the_cell_above_however_the_division_rounds() -> None:
    """``0.3 / 0.1`` is 2.9999999999999996: a start given as 0.3 m on 10 cm cells went to cell 2,
    the documented [c res, (c + 1) res) convention says 3; so for every border of a grid."""
    for origin, res in [((0.0, 0.0), 0.1), ((-0.5, -0.5), 0.05), ((-7.4, -7.1), 0.1)]:
        spec = GridSpec(origin, res, (400, 400))
        k = np.arange(1, 300)
        x = np.array([float(f"{origin[0] + kk * res:.10f}") for kk in k])  # as a user types it
        y = np.array([float(f"{origin[1] + kk * res:.10f}") for kk in k])
        row, col = spec.world_to_cell(x, y)
        assert np.array_equal(col, k) and np.array_equal(row, k), (origin, res)
        # just inside a cell stays there
        row, col = spec.world_to_cell(x - res / 3, y + res / 3)
        assert np.array_equal(col, k - 1) and np.array_equal(row, k)
