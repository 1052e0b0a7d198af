"""Putting source grids on one spec and combining them by a rule of Table I.

Grids of different specs are put on one spec before fusing: the union of their extents on the
first grid's cell lattice, padded with unknown (:func:`common_spec`). Specs whose cells do not
line up (another resolution, an origin off the lattice) are an error naming both.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from occfuse.core.fusion.rules import FUSION_RULES
from occfuse.core.grid import Grid, GridSpec, align_to
from occfuse.errors import GridError, short_repr

MAX_FUSED_CELLS = 400_000_000  # as build-grid's largest grid
_ALIGN_HINT = (
    "rebuild the grids on a common spec: build-grid with the same grid.resolution, and "
    "grid.origin a whole number of cells apart (-c CONFIG), or fuse straight from the log"
)


def common_spec(grids: Sequence[Grid], names: Sequence[str]) -> GridSpec:
    """The union of the grids' extents on the first grid's cell lattice.

    Raises
    ------
    GridError
        A grid's cells do not line up with the first grid's (resolution or origin), or the
        frames differ; the message names both grids and their specs.
    """
    first = grids[0]
    rows0, cols0 = first.spec.shape
    lo_r, lo_c, hi_r, hi_c = 0, 0, rows0, cols0
    for grid, name in zip(grids[1:], names[1:], strict=True):
        if grid.frame_id != first.frame_id:
            raise GridError(
                f"frame {short_repr(grid.frame_id, 60)} differs from {names[0]}'s "
                f"{short_repr(first.frame_id, 60)}",
                name,
                "build both grids in the same frame",
            )
        if not first.spec.aligned_with(grid.spec):
            raise GridError(
                f"{grid.spec} does not line up with {names[0]}'s {first.spec}", name, _ALIGN_HINT
            )
        dr, dc = first.spec.cell_offset(grid.spec)
        lo_r, lo_c = min(lo_r, dr), min(lo_c, dc)
        hi_r, hi_c = max(hi_r, dr + grid.spec.shape[0]), max(hi_c, dc + grid.spec.shape[1])
        if (hi_r - lo_r) * (hi_c - lo_c) > MAX_FUSED_CELLS:  # far apart: padding would not fit
            raise GridError(
                f"{grid.spec} lies so far from {names[0]}'s {first.spec} that "
                f"together they span {hi_r - lo_r}x{hi_c - lo_c} cells",
                name,
                "check the grids' origins: are they of the same map?",
            )
    ox, oy = first.spec.origin_m
    res = first.spec.resolution_m
    return GridSpec((ox + lo_c * res, oy + lo_r * res), res, (hi_r - lo_r, hi_c - lo_c))


def fuse_grids(
    grids: Sequence[Grid], names: Sequence[str], rule: str, params: dict[str, Any]
) -> tuple[Grid, dict[str, Grid]]:
    """``grids`` aligned on :func:`common_spec` and combined by ``rule``.

    Returns the fused grid (without meta) and the aligned sources by name.
    """
    spec = common_spec(grids, names)
    aligned = [g if g.spec == spec else align_to(g, spec) for g in grids]
    occupancy = FUSION_RULES[rule]([g.occupancy for g in aligned], **params)
    return Grid(occupancy, spec, grids[0].frame_id), dict(zip(names, aligned, strict=True))
