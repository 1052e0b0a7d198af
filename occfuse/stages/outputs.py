"""Where a grid goes: the main output and its viewing formats, as one value."""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from occfuse.core.grid import Grid
from occfuse.io.atomic import check_outputs
from occfuse.io.grids import npz_bytes, save_grid, save_npz, save_png
from occfuse.io.stdio import check_binary_stdout, is_stdio, refuse_output_stdio, write_stdout

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class GridOutputs:
    """A grid's files: ``output`` (``.npz``, ``.png``, ``.yaml``, or ``-`` for an ``.npz`` on
    standard output) and, optionally, a PNG
    (with its map_server sidecar), a map_server ``map.yaml`` + ``.pgm`` and an MCAP holding the
    grid as ``nav_msgs/OccupancyGrid``."""

    output: PathLike
    png: PathLike | None = None
    map_yaml: PathLike | None = None
    mcap_out: PathLike | None = None
    overwrite: bool = False

    def paths(self) -> list[PathLike]:
        """Every file the outputs create (sidecars included), to check up front.

        A PNG whose sidecar would be a map.yaml named among the outputs (``--png P.png
        --map-yaml P.yaml``) gets no sidecar of its own: that map.yaml (with its ``.pgm``) is
        written instead.
        """
        paths: list[PathLike] = [self.output]
        paths += [p for p in (self.png, self.map_yaml, self.mcap_out) if p is not None]
        for p in list(paths):
            suffix = Path(p).suffix.lower()
            if suffix == ".png" and self._png_sidecar(p):
                paths.append(Path(p).with_suffix(".yaml"))
            elif suffix in (".yaml", ".yml"):
                paths.append(Path(p).with_suffix(".pgm"))
        return paths

    def _png_sidecar(self, png: PathLike) -> bool:
        """Whether the PNG ``png`` gets its own ``.yaml``: not when a map.yaml output is it."""
        sidecar = Path(png).with_suffix(".yaml").resolve()
        yamls = [
            Path(p).resolve()
            for p in (self.output, self.map_yaml)
            if p is not None and Path(p).suffix.lower() in (".yaml", ".yml")
        ]
        return sidecar not in yamls

    def _save(self, grid: Grid, path: PathLike) -> None:
        """One output in the format of its suffix (a PNG without its sidecar if so ruled)."""
        if Path(path).suffix.lower() == ".png" and not self._png_sidecar(path):
            save_png(grid, path, self.overwrite, sidecar=False)
        else:
            save_grid(grid, path, self.overwrite)

    def check(self, inputs: Iterable[PathLike | None] = ()) -> None:
        """Refuse outputs that exist (without ``overwrite``), or are ``inputs``, before any work.

        ``output`` may be ``-``: the ``.npz`` goes to standard output (not to a terminal),
        after every file is written. The viewing formats need file names.
        """
        why = {
            "--png": "the PNG needs its .yaml sidecar beside it",
            "--map-yaml": "the map.yaml needs its .pgm beside it",
            "--mcap-out": "MCAP is written with seeks",
        }
        for option, value in (("--png", self.png), ("--map-yaml", self.map_yaml)):
            refuse_output_stdio(option, value, why[option])
        refuse_output_stdio("--mcap-out", self.mcap_out, why["--mcap-out"])
        if is_stdio(self.output):
            check_binary_stdout("a grid .npz")
        check_outputs([p for p in self.paths() if not is_stdio(p)], self.overwrite, inputs)

    def write(
        self,
        grid: Grid,
        npz_extra: dict[str, NDArray[Any]] | None = None,
        npz_meta: dict[str, Any] | None = None,
    ) -> None:
        """Write ``grid`` to every output; ``npz_extra`` arrays and ``npz_meta`` keys go into
        the main ``.npz`` only. An ``output`` of ``-`` is encoded first and written to
        standard output last, once every file is in place."""
        main = grid
        if npz_extra or npz_meta:
            meta = {**grid.meta, **(npz_meta or {})}
            main = Grid(grid.occupancy, grid.spec, grid.frame_id, meta)
        stdout = npz_bytes(main, npz_extra) if is_stdio(self.output) else None
        if stdout is None:
            if npz_extra or npz_meta:
                save_npz(main, self.output, self.overwrite, npz_extra)
            else:
                self._save(grid, self.output)
        for extra in (self.png, self.map_yaml):
            if extra is not None:
                self._save(grid, extra)
        if self.mcap_out is not None:
            # (mcap's writer imports importlib.metadata: 3 MB, loaded only when asked for)
            from occfuse.io.grid_mcap import save_grid_mcap

            save_grid_mcap(grid, self.mcap_out, self.overwrite)
        if stdout is not None:
            write_stdout(stdout)


def layer_arrays(layers: dict[str, Grid]) -> dict[str, NDArray[Any]]:
    """Source grids as ``.npz`` members: ``layers`` (k, rows, cols) float32, ``layer_names``."""
    names = list(layers)
    return {
        "layers": np.stack([layers[n].occupancy for n in names]).astype(np.float32),
        "layer_names": np.array(names, dtype=str),
    }
