"""A grid as ``nav_msgs/msg/OccupancyGrid`` in an MCAP file, for viewing in Foxglove or RViz."""

from __future__ import annotations

import os
from pathlib import Path

from occfuse.core.grid import Grid
from occfuse.io.grids import grid_to_occupancy_msg_values
from occfuse.io.log_writer import LogWriter


def save_grid_mcap(
    grid: Grid,
    path: str | os.PathLike[str],
    overwrite: bool = False,
    topic: str = "/map",
    stamp_ns: int = 0,
) -> Path:
    """Write ``grid`` as one ``nav_msgs/msg/OccupancyGrid`` message (0..100, -1 unknown).

    The message's origin and resolution are the grid's spec; rows run from the origin upward,
    as both OccupancyGrid and occfuse grids do, so no flip is needed.
    """
    values = grid_to_occupancy_msg_values(grid).reshape(grid.spec.shape)
    with LogWriter(path, overwrite=overwrite) as writer:
        writer.write_occupancy_grid(
            topic, values, grid.spec.origin_m, grid.spec.resolution_m, stamp_ns, grid.frame_id
        )
    return Path(path)
