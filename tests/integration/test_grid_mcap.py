"""Grids written as nav_msgs/OccupancyGrid read back through an independent reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from occfuse.core.grid import Grid, GridSpec
from occfuse.errors import OutputExistsError
from occfuse.io.grid_mcap import save_grid_mcap


def test_occupancy_grid_message_matches_the_grid(tmp_path: Path) -> None:
    from mcap_ros2.reader import read_ros2_messages

    occ = np.full((3, 4), 0.5, np.float32)
    occ[0, 0], occ[2, 3], occ[1, 1] = 1.0, 0.0, 0.7
    grid = Grid(occ, GridSpec((-1.0, 2.0), 0.1, (3, 4)))
    out = save_grid_mcap(grid, tmp_path / "g.mcap")
    (msg,) = [m.ros_msg for m in read_ros2_messages(str(out))]
    assert (msg.info.width, msg.info.height) == (4, 3)
    assert msg.info.resolution == pytest.approx(0.1)
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == (-1.0, 2.0)
    data = np.array(msg.data, dtype=np.int8).reshape(3, 4)
    assert data[0, 0] == 100 and data[2, 3] == 0 and data[1, 1] == 70
    assert data[0, 1] == -1  # unknown
    with pytest.raises(OutputExistsError):
        save_grid_mcap(grid, out)
