"""Where a grid goes: the main output and its viewing formats, as one value."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from occfuse.core.grid import Grid
from occfuse.io.atomic import check_outputs
from occfuse.io.grid_mcap import save_grid_mcap
from occfuse.io.grids import save_grid, save_npz

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class GridOutputs:
    """A grid's files: ``output`` (``.npz``, ``.png`` or ``.yaml``) and, optionally, a PNG
    (with its map_server sidecar), a map_server ``map.yaml`` + ``.pgm`` and an MCAP holding the
    grid as ``nav_msgs/OccupancyGrid``."""

    output: PathLike
    png: PathLike | None = None
    map_yaml: PathLike | None = None
    mcap_out: PathLike | None = None
    overwrite: bool = False

    def paths(self) -> list[PathLike]:
        """Every file the outputs create (sidecars included), to check up front."""
        paths: list[PathLike] = [self.output]
        paths += [p for p in (self.png, self.map_yaml, self.mcap_out) if p is not None]
        for p in list(paths):
            suffix = Path(p).suffix.lower()
            if suffix == ".png":
                paths.append(Path(p).with_suffix(".yaml"))
            elif suffix in (".yaml", ".yml"):
                paths.append(Path(p).with_suffix(".pgm"))
        return paths

    def check(self) -> None:
        """Refuse outputs that exist (without ``overwrite``) before any work is done."""
        check_outputs(self.paths(), self.overwrite)

    def write(
        self,
        grid: Grid,
        npz_extra: dict[str, NDArray[Any]] | None = None,
        npz_meta: dict[str, Any] | None = None,
    ) -> None:
        """Write ``grid`` to every output; ``npz_extra`` arrays and ``npz_meta`` keys go into
        the main ``.npz`` only."""
        if npz_extra or npz_meta:
            meta = {**grid.meta, **(npz_meta or {})}
            main = Grid(grid.occupancy, grid.spec, grid.frame_id, meta)
            save_npz(main, self.output, self.overwrite, npz_extra)
        else:
            save_grid(grid, self.output, self.overwrite)
        for extra in (self.png, self.map_yaml):
            if extra is not None:
                save_grid(grid, extra, self.overwrite)
        if self.mcap_out is not None:
            save_grid_mcap(grid, self.mcap_out, self.overwrite)


def layer_arrays(layers: dict[str, Grid]) -> dict[str, NDArray[Any]]:
    """Source grids as ``.npz`` members: ``layers`` (k, rows, cols) float32, ``layer_names``."""
    names = list(layers)
    return {
        "layers": np.stack([layers[n].occupancy for n in names]).astype(np.float32),
        "layer_names": np.array(names, dtype=str),
    }
