"""The nested-dissection ordering of grid cells (occfuse.core.planning.ordering)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.linalg import splu

from occfuse.core.planning.ordering import nested_dissection


def _laplacian(rows: np.ndarray, cols: np.ndarray, diag: float = 4.01) -> sp.csc_matrix:
    """The 4-neighbour grid M-matrix on the given cells."""
    n = len(rows)
    where = {(int(r), int(c)): k for k, (r, c) in enumerate(zip(rows, cols, strict=True))}
    i, j = [], []
    for k, (r, c) in enumerate(zip(rows, cols, strict=True)):
        for dr, dc in ((1, 0), (0, 1)):
            m = where.get((int(r) + dr, int(c) + dc))
            if m is not None:
                i += [k, m]
                j += [m, k]
    a = sp.csc_matrix((-np.ones(len(i)), (i, j)), shape=(n, n))
    return (a + sp.identity(n, format="csc") * diag).tocsc()


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 40),
    st.integers(1, 40),
    st.floats(0.05, 1.0),
    st.integers(1, 20),
    st.integers(0, 2**31),
)
def test_it_is_a_permutation(rows: int, cols: int, fill: float, leaf: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    r, c = np.nonzero(rng.random((rows, cols)) < fill)
    perm = nested_dissection(r, c, leaf)
    assert perm.dtype == np.int64
    assert np.array_equal(np.sort(perm), np.arange(len(r)))


def test_no_cells() -> None:
    assert len(nested_dissection(np.zeros(0, np.int64), np.zeros(0, np.int64))) == 0


def test_the_top_separator_comes_last_and_separates() -> None:
    r, c = np.divmod(np.arange(30 * 50), 50)  # 30 rows, 50 columns: cut across the columns
    perm = nested_dissection(r, c, leaf=8)
    last = perm[-30:]
    assert len(set(c[last])) == 1  # one whole column, numbered after everything else
    line = int(c[last][0])
    assert 20 <= line <= 30
    first = perm[: len(perm) - 30]
    before, after = first[: (c[first] < line).sum()], first[(c[first] < line).sum() :]
    assert (c[before] < line).all() and (c[after] > line).all()  # the halves, one after the other


def test_leaves_keep_their_cells_together() -> None:
    r, c = np.divmod(np.arange(6 * 6), 6)
    assert np.array_equal(nested_dissection(r, c, leaf=36), np.lexsort((c, r)))


@pytest.mark.parametrize("shape", ["square", "ring"])
def test_a_factorisation_in_this_order_solves_as_minimum_degree_does(shape: str) -> None:
    n = 40
    yy, xx = np.mgrid[:n, :n]
    keep = np.ones((n, n), bool)
    if shape == "ring":
        d = np.hypot(yy - n / 2, xx - n / 2)
        keep = (d > 8) & (d < 18)
    r, c = yy[keep], xx[keep]
    a = _laplacian(r, c)
    b = np.zeros((len(r), 2))
    b[0, 0], b[-1, 1] = 1e300, 1.0  # values spanning many decades
    options = {"SymmetricMode": True}
    ref = splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=options).solve(b)
    perm = nested_dissection(r, c, leaf=16)
    lu = splu(
        a[perm][:, perm].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options=options
    )
    x = np.empty_like(b)
    x[perm] = lu.solve(b[perm])
    assert (ref > 0).all()
    assert (np.abs(x - ref) / ref).max() < 1e-12


def test_the_cut_goes_through_a_door_not_across_the_floor() -> None:
    """Two rooms joined by a 3-cell door in a wall: the door alone is the top separator."""
    free = np.ones((40, 60), bool)
    free[:, 25] = False  # the wall (its cells are not unknowns)
    free[18:21, 25] = True  # the door
    r, c = np.nonzero(free)
    perm = nested_dissection(r, c)
    assert sorted(zip(r[perm[-3:]], c[perm[-3:]], strict=True)) == [(18, 25), (19, 25), (20, 25)]
    first = perm[:-3]
    left = (c[first] < 25).sum()
    assert left == 40 * 25 and (c[first[:left]] < 25).all() and (c[first[left:]] > 25).all()
    # the fill is that of two rooms apart: less than in a median-line order of the same cells
    a = _laplacian(r, c)
    lu = splu(a[perm][:, perm].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0)
    median = np.lexsort((r, c))  # (any order: here columns one after another)
    lu_band = splu(a[median][:, median].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0)
    assert lu.L.nnz < lu_band.L.nnz


def test_apart_pieces_are_cut_between_them_with_no_separator() -> None:
    """Cells in two pieces with a gap between them: the line in the gap holds no cell, so each
    piece is numbered on its own, one after the other."""
    r, c = np.divmod(np.arange(20 * 30), 30)
    keep = (c < 12) | (c > 17)
    r, c = r[keep], c[keep]
    perm = nested_dissection(r, c)
    left = int((c < 12).sum())
    assert (c[perm[:left]] < 12).all() and (c[perm[left:]] > 17).all()
