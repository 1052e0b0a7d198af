"""A grid as ``nav_msgs/msg/OccupancyGrid`` in an MCAP file, for viewing in Foxglove or RViz;
a planned path over it as ``nav_msgs/msg/Path``."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from occfuse.core.grid import Grid
from occfuse.io.grids import grid_to_occupancy_msg_values
from occfuse.io.log_writer import LogWriter

_MAX_STAMP = 2**31 * 1_000_000_000


def save_grid_mcap(
    grid: Grid,
    path: str | os.PathLike[str],
    overwrite: bool = False,
    topic: str = "/map",
    stamp_ns: int | None = None,
) -> Path:
    """Write ``grid`` as one ``nav_msgs/msg/OccupancyGrid`` message (0..100, -1 unknown).

    The message's origin and resolution are the grid's spec; rows run from the origin upward,
    as both OccupancyGrid and occfuse grids do, so no flip is needed. Its log time, publish
    time, header stamp and ``map_load_time`` are ``stamp_ns``, by default the grid's
    ``meta["stamp_ns"]`` (the last reading integrated, so that a viewer shows the map over the
    log), or 0 for a grid without one.
    """
    if stamp_ns is None:
        stamp_ns = grid_stamp_ns(grid)
    values = grid_to_occupancy_msg_values(grid).reshape(grid.spec.shape)
    with LogWriter(path, overwrite=overwrite) as writer:
        writer.write_occupancy_grid(
            topic, values, grid.spec.origin_m, grid.spec.resolution_m, stamp_ns, grid.frame_id
        )
    return Path(path)


def save_plan_mcap(
    grid: Grid,
    xy: np.ndarray,
    path: str | os.PathLike[str],
    overwrite: bool = False,
) -> Path:
    """Write the grid planned on (``/map``) and the path (``/plan``, as Nav2 names it).

    ``xy`` (n, 2) are the waypoints in metres in the grid's frame (none when no path was
    found: an empty Path). Both messages carry the grid's stamp (see :func:`save_grid_mcap`)
    and frame, so a viewer shows the path over its map.
    """
    stamp_ns = grid_stamp_ns(grid)
    values = grid_to_occupancy_msg_values(grid).reshape(grid.spec.shape)
    with LogWriter(path, overwrite=overwrite) as writer:
        writer.write_occupancy_grid(
            "/map", values, grid.spec.origin_m, grid.spec.resolution_m, stamp_ns, grid.frame_id
        )
        writer.write_path("/plan", xy, stamp_ns, grid.frame_id)
    return Path(path)


def grid_stamp_ns(grid: Grid) -> int:
    """``meta["stamp_ns"]`` when it is a usable stamp, else 0.

    Usable: an int that a ``builtin_interfaces/Time`` (int32 seconds) can hold, not negative.
    """
    stamp = grid.meta.get("stamp_ns")
    if isinstance(stamp, bool) or not isinstance(stamp, int) or not 0 <= stamp < _MAX_STAMP:
        return 0
    return stamp
