"""Fusion of occupancy grids: the grid-level rules of the paper's Section III-B and III-C.

Every rule takes the source grids (probability arrays of one shape, 0.5 unknown) and keyword
parameters, and returns the fused probabilities; :data:`FUSION_RULES` maps each rule's name to
it. All rules share one signature::

    rule(grids: Sequence[ndarray], *, threshold: float, acc: int) -> ndarray (float32)

Unused keywords are accepted and ignored, so a caller can pass the same parameters to any rule.
This module is pure (numpy, and OpenCV's dilation for eq. 20's test).

Speed. Each rule's cell-wise part is evaluated in blocks of rows (:func:`_by_rows`) that fit in
the processor's cache, with exactly the operations and dtypes of the whole-array expressions,
so the results are bit-identical to them; eq. 20's test ``max over the window > T`` is the
dilation of the cells ``> T`` (a maximum exceeds ``T`` iff one of the values does), done on a
``uint8`` mask.

Symbols follow the paper (Štěpán, Kulich, Přeučil, "Robust Data Fusion with Occupancy Grid"):
``P`` a cell's probability of being occupied, ``T`` the threshold ``T_Occ``, ``acc`` the
additional inaccuracy of the less accurate sensor in cells.

Order of the grids
------------------
``two-grid`` is symmetric: the order does not matter. The different-precision rules
(``two-grid-acc``, ``occfuse-evidence``) are not: the grids go from the *least* accurate (the
sonar, the paper's grid 1) to the most accurate (camera, then laser; the paper's grid 2).

Conventions this module fixes where the paper is silent
-------------------------------------------------------
- ``1 · 0 = 0 / 0`` in eq. 19 (one grid certainly occupied, another certainly free): the
  result is 1. The paper's first rule says a cell that any sensor marks occupied above ``T``
  ends occupied, and eq. 18 maps every such cell to exactly 1, so "occupied wins" is the only
  reading consistent with it.
- More than two grids: eq. 19 is associative and commutative (it is the sum of log-odds), so
  ``two-grid`` applies it to all modified grids at once (:func:`bayes_all`); ``two-grid-acc``
  folds eq. 21 left to right, each grid being more accurate than everything fused before it
  (see :func:`two_grid_acc`);
  ``occfuse-evidence`` takes ``grids[0]`` as the wide-beam sensor and fuses all the others as
  precise sensors (see :func:`occfuse_evidence`).
- eq. 21's "otherwise" branch is grid 2's own, unmodified value, as the text says ("the cell
  value in the resulting grid is equal to the value in the camera grid").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import reduce
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from occfuse.core.fusion.params import (
    DEFAULT_ACC,
    DEFAULT_EVIDENCE_THRESHOLD,
    DEFAULT_THRESHOLD,
    check_acc,
    check_threshold,
)
from occfuse.errors import UsageError


class FusionRule(Protocol):
    """The one signature of every entry of :data:`FUSION_RULES`."""

    def __call__(
        self,
        grids: Sequence[ArrayLike],
        *,
        threshold: float = ...,
        acc: int = ...,
        **params: Any,
    ) -> NDArray[np.float32]: ...


# --- the equations --------------------------------------------------------------------------


def _float(p: ArrayLike) -> NDArray[np.floating[Any]]:
    """``p`` as an array of its own float dtype (float32 grids stay float32), else float64."""
    arr = np.asarray(p)
    return arr if arr.dtype.kind == "f" else arr.astype(np.float64)


def modify(p: ArrayLike, threshold: float = DEFAULT_THRESHOLD) -> NDArray[np.float64]:
    """Eq. 18: ``P_mod`` = 1 above ``T``, ``[0.5, T]`` stretched onto ``[0.5, 1]``, else ``P``.

    The stretch ``(P + T - 1) / (2T - 1)`` is continuous at both ends (0.5 stays 0.5, ``T``
    becomes 1), so the result is monotonic in ``P``; unknown cells stay unknown. ``P > T`` is
    decided in the input's own dtype (a float32 cell holding 0.8 is not above ``T = 0.8``);
    the values are float64.
    """
    t = check_threshold(threshold)
    q = _float(p)
    q64 = q.astype(np.float64, copy=False)
    out = (q64 + (t - 1.0)) / (2.0 * t - 1.0)
    np.minimum(out, 1.0, out=out)
    out = np.where(q >= 0.5, out, q64)
    np.putmask(out, q > t, 1.0)
    return out


def bayes(p1: ArrayLike, p2: ArrayLike) -> NDArray[np.float64]:
    """Eq. 19: ``P1 P2 / (P1 P2 + (1 - P1)(1 - P2))``; ``1 · 0 = 0 / 0`` gives 1 (occupied wins).

    Commutative and associative, with 0.5 as the identity (it adds log-odds); in float64.
    """
    return bayes_all([p1, p2])


def bayes_all(ps: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """Eq. 19 for N grids at once: ``prod P / (prod P + prod (1 - P))``, in float64.

    A cell with an exact 1 among its values is 1 (``0 / 0`` when there is also an exact 0:
    occupied wins), one with an exact 0 and no 1 is 0. Computed in one pass rather than by
    folding the pairwise rule, so the result does not depend on the order (a pairwise fold
    can round ``0.99999999`` twice to 1.0 and then let it win over a 0).
    """
    arrays = [np.asarray(p, dtype=np.float64) for p in ps]
    num = reduce(np.multiply, arrays)
    den = reduce(np.multiply, (1.0 - a for a in arrays))
    den += num
    out = np.ones(num.shape, dtype=np.float64)
    np.divide(num, den, out=out, where=den > 0.0)
    return out


def neighbourhood_max(p: ArrayLike, acc: int = DEFAULT_ACC) -> NDArray[np.floating[Any]]:
    """Eq. 20: the maximum of ``P`` over the ``(2 acc + 1) x (2 acc + 1)`` window of each cell.

    The window is cut at the grid's border (``mode="nearest"`` repeats the edge, which does not
    change a maximum).
    """
    from scipy import ndimage  # here, not at the top: keeps `occfuse --help` quick

    a = check_acc(acc)
    q = _float(p)
    if a == 0:
        return q
    out: NDArray[np.floating[Any]] = ndimage.maximum_filter(q, size=2 * a + 1, mode="nearest")
    return out


_BLOCK_CELLS = 1 << 15  # cells of one block of :func:`_by_rows` (float64 temporaries ~256 kB)


def _by_rows(
    shape: tuple[int, ...],
    dtype: DTypeLike,
    cellwise: Callable[[slice], NDArray[Any]],
) -> NDArray[Any]:
    """``cellwise`` evaluated on blocks of rows: ``out[rows] = cellwise(rows)``.

    ``cellwise`` must be cell-wise (each output cell depends only on the same cell of its
    inputs); the whole-array result is then the same, bit for bit, with its temporaries kept in
    cache instead of allocated grid-sized.
    """
    out = np.empty(shape, dtype)
    step = max(1, _BLOCK_CELLS // max(1, int(np.prod(shape[1:]))))
    for r0 in range(0, shape[0], step):
        rows = slice(r0, min(r0 + step, shape[0]))
        out[rows] = cellwise(rows)
    return out


def _near_above(p: NDArray[Any], t: float, a: int) -> NDArray[np.bool_]:
    """Eq. 20's test ``neighbourhood_max(p, a) > t`` as the dilation of ``p > t``.

    The maximum over a window exceeds ``t`` iff one of its values does (the comparison made in
    ``p``'s own dtype either way), and the window is cut at the border in both.
    """
    import cv2  # here, not at the top: keeps `occfuse --help` quick

    above = _by_rows(p.shape, np.uint8, lambda rows: p[rows] > t)
    if a == 0 or above.size == 0:
        return above.view(np.bool_)
    kernel = np.ones((2 * a + 1, 2 * a + 1), np.uint8)
    out: NDArray[np.bool_] = cv2.dilate(above, kernel).view(np.bool_)
    return out


def _arrays(grids: Sequence[ArrayLike], rule: str, minimum: int = 1) -> list[NDArray[Any]]:
    """The grids as float arrays of one shape, or a :class:`UsageError`."""
    arrays = [np.asarray(g) for g in grids]
    if len(arrays) < minimum:
        raise UsageError(f"fusion rule {rule} needs at least {minimum} grid(s), got {len(arrays)}")
    shapes = {a.shape for a in arrays}
    if len(shapes) != 1 or arrays[0].ndim != 2:
        raise UsageError(
            f"fusion rule {rule}: grids must be 2-D arrays of one shape, got "
            f"{', '.join(str(a.shape) for a in arrays)}",
            hint="align them first (occfuse.core.grid.align_to)",
        )
    return arrays


def _out(p: NDArray[Any]) -> NDArray[np.float32]:
    """The fused probabilities as float32, clipped against rounding outside [0, 1]."""
    out: NDArray[np.float32] = np.clip(p, 0.0, 1.0).astype(np.float32, copy=False)
    return out


# --- the rules ------------------------------------------------------------------------------


def two_grid(
    grids: Sequence[ArrayLike],
    *,
    threshold: float = DEFAULT_THRESHOLD,
    acc: int = DEFAULT_ACC,
    **params: Any,
) -> NDArray[np.float32]:
    """Two grids (paper III-B, eq. 18-19): modify every grid by eq. 18, then fold eq. 19.

    A cell that any grid holds above ``T`` ends at exactly 1. For N grids the result is
    ``prod P_mod / (prod P_mod + prod (1 - P_mod))``, 1 where any ``P_mod`` is 1; it does not
    depend on the order of the grids, and an all-unknown grid among them changes nothing.
    ``acc`` is ignored.
    """
    t = check_threshold(threshold)
    arrays = _arrays(grids, "two-grid")
    return _by_rows(
        arrays[0].shape, np.float32, lambda r: _out(bayes_all([modify(a[r], t) for a in arrays]))
    )


def _acc_step(
    less: NDArray[Any], more: NDArray[Any], t: float, a: int, last: bool = False
) -> NDArray[Any]:
    """Eq. 20-21 for one pair: Bayes of the modified grids where ``P_neigh(less) > T``, else
    the more accurate grid's own value (float64, or the rule's float32 output if ``last``)."""
    near = _near_above(less, t, a)

    def cellwise(r: slice) -> NDArray[Any]:
        step = np.where(near[r], bayes(modify(less[r], t), modify(more[r], t)), more[r])
        return _out(step) if last else step

    dtype = np.float32 if last else np.result_type(np.float64, more.dtype)
    return _by_rows(less.shape, dtype, cellwise)


def two_grid_acc(
    grids: Sequence[ArrayLike],
    *,
    threshold: float = DEFAULT_THRESHOLD,
    acc: int = DEFAULT_ACC,
    **params: Any,
) -> NDArray[np.float32]:
    """Two grids of different precision (paper III-C, eq. 20-21).

    ``grids[0]`` is the less accurate sensor (the paper's grid 1, the sonar), ``grids[1]`` the
    more accurate one (grid 2: laser or camera). Where the maximum of grid 1 over the
    ``(2 acc + 1)^2`` window around a cell (eq. 20) exceeds ``T``, the cell is eq. 19 of the
    eq. 18-modified values; elsewhere it is grid 2's value, unmodified ("the cell value in the
    resulting grid is equal to the value in the camera grid"): grid 1's evidence is cancelled
    where grid 1 saw no obstacle near the cell. The printed ``POcc1(l)`` in eq. 21 is read as
    ``P1(c)``.

    Not symmetric: an all-unknown grid 1 gives grid 2 unchanged, but an all-unknown grid 2
    keeps grid 1 only near grid 1's obstacles and leaves everything else unknown.

    More than two grids are folded left to right, ``F = g0; F = rule(F, g_k)``: each grid is
    taken as more accurate than everything fused before it, so pass them from the least to the
    most accurate (e.g. sonar, camera, laser).
    """
    t, a = check_threshold(threshold), check_acc(acc)
    arrays = [_float(x) for x in _arrays(grids, "two-grid-acc", minimum=2)]
    fused = arrays[0]
    for k, more in enumerate(arrays[1:], start=2):
        fused = _acc_step(fused, more, t, a, last=k == len(arrays))
    return fused


def occfuse_evidence(
    grids: Sequence[ArrayLike],
    *,
    threshold: float = DEFAULT_THRESHOLD,
    acc: int = DEFAULT_ACC,
    evidence_threshold: float = DEFAULT_EVIDENCE_THRESHOLD,
    sees_floor: Sequence[bool] | None = None,
    **params: Any,
) -> NDArray[np.float32]:
    """Evidence-aware fusion (occfuse's own rule): a sensor clears only what it can see.

    ``grids[0]`` is the wide-beam sensor (the sonar, filtered by the laser when the laser is
    available); ``grids[1:]`` are the precise sensors (camera, laser), least accurate first,
    fused among themselves into ``A`` by the same turn-round: starting from the most accurate
    (eq. 18-modified), each less accurate one is Bayes-fused (eq. 19, modified) in only where it
    lies farther than ``acc`` cells from every obstacle the more accurate ones hold above ``T``
    (the camera's depth blur around the laser's walls is dropped, a box the camera sees below
    the laser's plane is kept; a precise obstacle above ``T`` stays 1). Then, per cell, where
    "precise obstacle" means one of the most accurate sensor (``grids[-1]``: the laser when it
    is there; the camera's depth error grows with the square of the distance and is the
    sonar's at a few metres, so it does not explain the sonar away):

    1. within ``acc`` cells of a precise obstacle (``max over the window of P > T``, eq. 20
       applied to that grid): ``A``. A precise sensor has mapped that surface;
       the wide beam's evidence around it is the same surface blurred, so it is dropped;
    2. elsewhere: eq. 19 of ``P_mod(S; T_s)`` and ``A``, where ``P_mod(S; T_s)`` is eq. 18 with
       the stricter ``T_s = max(evidence_threshold, T)``. A wide-beam obstacle above ``T_s`` is
       one the precise sensors cannot see (a box below the laser's scan plane): their free
       evidence cannot clear it and it ends at 1. Weaker wide-beam evidence (one far arc seen
       from a few poses) is only stretched over ``[0.5, T_s]`` and the precise sensors' free
       evidence outvotes it.
    3. but where a precise grid flagged in ``sees_floor`` (one flag per grid: a camera watching
       the floor) holds the cell free, ``P < 1 - T``, farther than ``acc`` cells from that
       grid's own obstacles, the wide beam's obstacle evidence is dropped however strong (its
       ``P_mod`` capped at 0.5; its free evidence is kept). The camera sees the floor itself:
       anything standing there, a box below the laser's plane included, would have hidden it,
       so a strong wide-beam obstacle there is an echo from elsewhere in the cone (an edge at
       the cone's rim, smeared along the arc by many poses). The laser's free evidence holds
       only in its plane and is not flagged; within ``acc`` of the camera's own obstacles its
       free cells may be its depth blur and do not count. A transparent wall (the camera sees
       the floor behind it) is the case this gives up.

    Compared with eq. 20-21, the neighbourhood test is turned round: the paper cancels the
    sonar where the *sonar* saw no obstacle near the cell (which keeps every sonar arc, since
    each arc is its own neighbourhood); this rule cancels it where a *precise* sensor explains
    it, and asks for more evidence where nothing explains it.

    An all-unknown ``grids[0]`` gives :func:`two_grid` of the precise grids; not symmetric.
    Without ``sees_floor`` (all ``False``) step 3 never applies.
    """
    t, a = check_threshold(threshold), check_acc(acc)
    ts = max(check_threshold(evidence_threshold), t)
    arrays = _arrays(grids, "occfuse-evidence", minimum=2)
    wide, precise = _float(arrays[0]), [_float(p) for p in arrays[1:]]
    # the precise sensors among themselves, by the same rule: from the most accurate down, a
    # more accurate sensor explains the surfaces it maps, and a less accurate one (the camera,
    # whose depth error grows with the distance) adds evidence only away from them
    explained = _near_above(precise[-1], t, a)  # by the most accurate sensor only
    floor = _floor_flags(sees_floor, len(arrays))
    seen_floor = np.zeros(wide.shape, np.bool_)
    for p, flag in zip(precise, floor[1:], strict=True):
        if flag:  # seen as floor, away from this sensor's own obstacles (its depth blur)
            seen_floor |= (p < 1.0 - t) & ~_near_above(p, t, a)
    nears = []
    mapped = precise[-1]
    for raw in reversed(precise[:-1]):
        nears.append(_near_above(mapped, t, a))
        mapped = np.maximum(mapped, raw)

    def cellwise(r: slice) -> NDArray[np.float32]:
        modified = [modify(p[r], t) for p in precise]
        fused_precise: NDArray[np.float64] = np.asarray(modified[-1], np.float64)
        for near, mod in zip(nears, reversed(modified[:-1]), strict=True):
            fused_precise = np.where(near[r], fused_precise, bayes_all([mod, fused_precise]))
        wide_mod = modify(wide[r], ts)
        np.putmask(wide_mod, seen_floor[r] & (wide_mod > 0.5), 0.5)  # its obstacle evidence
        unexplained = bayes_all([wide_mod, fused_precise])
        return _out(np.where(explained[r], fused_precise, unexplained))

    return _by_rows(wide.shape, np.float32, cellwise)


def _floor_flags(sees_floor: Sequence[bool] | None, n: int) -> list[bool]:
    """``sees_floor`` as one flag per grid (all ``False`` when not given), or a UsageError."""
    if sees_floor is None:
        return [False] * n
    flags = [bool(f) for f in sees_floor]
    if len(flags) != n:
        raise UsageError(
            f"fusion rule occfuse-evidence: sees_floor has {len(flags)} flag(s) for {n} grids"
        )
    return flags


FUSION_RULES: dict[str, FusionRule] = {
    "two-grid": two_grid,
    "two-grid-acc": two_grid_acc,
    "occfuse-evidence": occfuse_evidence,
}
"""Grid-level fusion rules by name; every entry has the signature of :class:`FusionRule`."""


def fuse(grids: Sequence[ArrayLike], rule: str, **params: Any) -> NDArray[np.float32]:
    """Apply the rule named ``rule`` of :data:`FUSION_RULES` to ``grids``.

    Raises
    ------
    UsageError
        ``rule`` is not a known rule, or the grids or parameters do not fit it.
    """
    try:
        func = FUSION_RULES[rule]
    except KeyError:
        raise UsageError(
            f"unknown fusion rule {rule!r}", hint=f"use one of {', '.join(FUSION_RULES)}"
        ) from None
    return func(grids, **params)
