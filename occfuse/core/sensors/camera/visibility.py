"""Visibility post-processing along beams from the camera (eq. 14-15), into ranges.

Along a beam, cells ``c_1, c_2, ...`` have occupancy ``P(c_k)`` from the colour profile and free
probability ``F(c_k) = 1 - P(c_k)``. Eq. 14 (printed with ``POcc`` but about free space, see
docs/PAPER-NOTES.md) gives each cell the post-processed free probability
``Fnew(c_k) = F(c_k) · A(C_{k-1})`` where ``A`` accumulates the cells before it, either as

- ``product``: ``A(C ∪ {c}) = F(c) A(C)``, ``A(∅) = 1``; or
- ``bayes`` (eq. 15): ``A(C ∪ {c}) = F(c) A / (F(c) A + (1 - F(c)) (1 - A))``, clamped to
  ``[clamp, 1 - clamp]`` after every step (else A = 1 would be absorbing), ``A(∅) = 1 - clamp``.

The obstacle border is the first cell where ``Fnew`` stays below ``threshold`` for ``run``
(three) succeeding cells; its distance is the beam's range. A beam with no border ends where
it leaves the view (a max-range reading, trailing below-threshold cells excluded). Cells
behind the border are not used.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

Accumulation = Literal["bayes", "product"]
ACCUMULATIONS: tuple[str, ...] = ("bayes", "product")


@dataclass(frozen=True)
class VisibilityParams:
    """Eq. 14-15 choices: accumulation, border threshold and run length, Bayes clamp."""

    accumulation: Accumulation = "bayes"
    threshold: float = 0.5
    run: int = 3
    clamp: float = 0.02

    def __post_init__(self) -> None:
        if self.accumulation not in ACCUMULATIONS:
            raise ValueError(f"accumulation must be one of {ACCUMULATIONS}")
        if not 0 < self.threshold < 1 or self.run < 1 or not 0 < self.clamp < 0.5:
            raise ValueError("visibility needs 0 < threshold < 1, run >= 1, 0 < clamp < 0.5")


@dataclass(frozen=True, eq=False)
class BeamRanges:
    """One range per beam: ``start`` and ``range`` (m from the foot), ``hit`` (border found).

    ``range`` is NaN and ``hit`` False for a beam with no cell in view.
    """

    start: np.ndarray
    range: np.ndarray
    hit: np.ndarray


def post_process(
    p_occ: np.ndarray, valid: np.ndarray, params: VisibilityParams = VisibilityParams()
) -> np.ndarray:
    """Eq. 14: ``Fnew`` (n_beams, n_steps) from cell occupancies along beams; NaN where invalid.

    ``valid`` marks in-view steps; an invalid step does not change the accumulation.
    """
    free = np.where(valid, 1.0 - np.asarray(p_occ, float), 1.0)
    n_beams, n_steps = free.shape
    out = np.full(free.shape, np.nan)
    if params.accumulation == "product":
        acc = np.cumprod(free, axis=1)
        before = np.concatenate([np.ones((n_beams, 1)), acc[:, :-1]], axis=1)
        out[valid] = (free * before)[valid]
        return out
    # the recurrence runs along the steps, for all beams at once; steps as rows, so that each
    # step's beams are contiguous, and the state before each step kept for one product after
    lo, hi = params.clamp, 1.0 - params.clamp
    free_t, valid_t = np.ascontiguousarray(free.T), np.ascontiguousarray(valid.T)
    before = np.empty_like(free_t)
    a = np.full(n_beams, hi)
    num, den = np.empty(n_beams), np.empty(n_beams)
    for k in range(n_steps):
        before[k] = a
        f = free_t[k]
        np.multiply(f, a, out=num)
        np.multiply(1.0 - f, 1.0 - a, out=den)
        den += num
        np.maximum(den, 1e-12, out=den)
        nxt = num / den
        np.maximum(nxt, lo, out=nxt)  # np.clip, without its per-call overhead
        np.minimum(nxt, hi, out=nxt)
        a = np.where(valid_t[k], nxt, a)
    out[valid] = (free * before.T)[valid]
    return out


def first_run(mask: np.ndarray, run: int) -> np.ndarray:
    """Index of the first step starting ``run`` succeeding True steps per row, -1 if none."""
    n = mask.shape[1]
    if n < run:
        return np.full(mask.shape[0], -1)
    ok = mask[:, : n - run + 1].copy()
    for j in range(1, run):
        ok &= mask[:, j : n - run + 1 + j]
    return np.where(ok.any(1), ok.argmax(1), -1)


def beam_ranges(
    p_occ: np.ndarray,
    valid: np.ndarray,
    dist: np.ndarray,
    params: VisibilityParams = VisibilityParams(),
) -> tuple[BeamRanges, np.ndarray]:
    """Post-process beams (eq. 14-15) and detect the first obstacle border on each.

    Parameters
    ----------
    p_occ
        (n_beams, n_steps) cell occupancy along the beams.
    valid
        (n_beams, n_steps) bool, in view.
    dist
        (n_steps,) m from the beams' origin.

    Returns
    -------
    BeamRanges, and the post-processed free probability ``Fnew`` (NaN where invalid).
    """
    fnew = post_process(p_occ, valid, params)
    with np.errstate(invalid="ignore"):
        below = valid & (fnew < params.threshold)
    k = first_run(below, params.run)
    hit = k >= 0
    any_valid = valid.any(1)
    first = np.where(any_valid, valid.argmax(1), 0)
    n = valid.shape[1]
    last = np.where(any_valid, n - 1 - valid[:, ::-1].argmax(1), 0)
    # no border: the end of the view, less any trailing below-threshold cells
    steps = np.arange(n)
    trailing = below | ~valid | (steps[None, :] > last[:, None])
    not_trailing = ~trailing
    last_good = np.where(not_trailing.any(1), n - 1 - not_trailing[:, ::-1].argmax(1), first)
    end = np.where(hit, k, np.minimum(last_good, last))
    rng = np.where(any_valid, dist[end], np.nan)
    start = np.where(any_valid, dist[first], np.nan)
    return BeamRanges(start, rng, hit & any_valid), fnew
