"""Planned paths on disk: ``path.json``, ``x,y`` CSV, an overlay PNG and a potential PNG.

``path.json`` (docs/ARCHITECTURE.md) holds ``found``, ``start`` and ``goal`` (the world
point asked for, in metres, and its cell ``[row, col]``), the waypoints in world coordinates
and the cell each lies in (half a cell apart along the field's gradient; cell centres with
``path: cells``), the solver and its parameters (``path`` among them), ``iterations``,
``length_m``, ``min_clearance_m`` (smallest distance of a waypoint's cell centre to an
obstacle cell's centre in the planning grid), warnings, and the input grid with its SHA-256.
The CSV has a header ``x,y`` and one waypoint per line. Every file is written atomically.

Images follow the grid PNG convention: one pixel per cell, the top image row is the highest y.
The overlay is the grid in gray (``255 · (1 − P)``) with the cells the robot's radius blocks
tinted orange, the path red, start green and goal blue. The potential image is ``ln U`` scaled
linearly from its smallest finite value (1) to the goal's (255); U = 0 is black.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from occfuse import __version__
from occfuse.core.grid import GridSpec
from occfuse.core.planning.planner import Plan, PlanningGrid
from occfuse.errors import OccfuseError
from occfuse.io.atomic import write_bytes_atomic, write_text_atomic
from occfuse.io.stdio import is_stdio, read_stdin, write_stdout

StrPath = str | os.PathLike[str]

FORMAT = "occfuse.path/1"
_HINT = "write it with occfuse plan"
_TINT = np.array([0, 140, 255], np.float64)  # BGR orange
_PATH, _START, _GOAL = (0, 0, 255), (0, 200, 0), (255, 0, 0)


@dataclass(frozen=True)
class PathFile:
    """A path read back: cells (n, 2) int64 ``[row, col]``, waypoints (n, 2) float64 metres."""

    found: bool
    cells: NDArray[np.int64]
    waypoints_m: NDArray[np.float64]
    document: dict[str, Any]


class PathFormatError(OccfuseError):
    """A path file is unreadable or not an occfuse path."""


# --- documents ---------------------------------------------------------------------------------


def path_document(
    result: Plan,
    spec: GridSpec,
    start_m: tuple[float, float],
    goal_m: tuple[float, float],
    grid_source: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``path.json`` content of ``result`` planned on a grid of ``spec``.

    A pure function of the plan: the same grid and parameters give the same bytes, from
    ``occfuse plan`` and from ``occfuse run`` alike (the planning time is not in it).
    """
    x, y = spec.cell_to_world(result.points[:, 0], result.points[:, 1])
    params = {k: v for k, v in asdict(result.params).items() if k != "solver"}
    return {
        "format": FORMAT,
        "occfuse_version": __version__,
        "found": result.found,
        "start": _end(start_m, result.start),
        "goal": _end(goal_m, result.goal),
        "solver": result.params.solver,
        "parameters": params,
        "iterations": result.iterations,
        "length_m": round(result.length_m, 6),
        "min_clearance_m": _finite(result.min_clearance_m),
        "completed_steps": result.completed_steps,
        "warnings": list(result.warnings),
        "grid": {
            **(grid_source or {}),
            "resolution_m": spec.resolution_m,
            "origin_m": list(spec.origin_m),
            "shape": list(spec.shape),
        },
        "waypoints": {
            "world_m": np.round(np.c_[x, y], 9).tolist(),
            "cells": result.point_cells.tolist(),
        },
    }


def _end(xy: tuple[float, float], cell: tuple[int, int]) -> dict[str, Any]:
    return {"world_m": [float(xy[0]), float(xy[1])], "cell": [int(cell[0]), int(cell[1])]}


def _finite(value: float) -> float | None:
    return None if not math.isfinite(value) else round(value, 6)


def path_json_text(document: dict[str, Any]) -> str:
    """``document`` as the text of a ``path.json``: JSON, one top-level key a line."""
    items = [f" {json.dumps(k)}: {json.dumps(v, allow_nan=False)}" for k, v in document.items()]
    return "{\n" + ",\n".join(items) + "\n}\n"


def write_path_json(path: StrPath, document: dict[str, Any], overwrite: bool = False) -> None:
    """Write ``document`` as JSON, one top-level key a line, atomically (``-``: standard
    output)."""
    text = path_json_text(document)
    if is_stdio(path):
        write_stdout(text.encode("utf-8"))
    else:
        write_text_atomic(path, text, overwrite)


def read_path_json(path: StrPath) -> PathFile:
    """Read a ``path.json`` written by :func:`write_path_json` (``-``: from standard input).

    Raises
    ------
    PathFormatError
        Not readable, not JSON, or without the keys of an occfuse path.
    """
    p = Path(path)
    try:
        if is_stdio(path):
            text = read_stdin("a path.json").decode("utf-8")
        else:
            text = p.read_text(encoding="utf-8")
        doc = json.loads(text)
        cells = np.asarray(doc["waypoints"]["cells"], dtype=np.int64).reshape(-1, 2)
        world = np.asarray(doc["waypoints"]["world_m"], dtype=np.float64).reshape(-1, 2)
        found = doc["found"]
    except RecursionError as err:  # json decodes nested arrays and objects recursively
        raise PathFormatError("not an occfuse path file (nested too deeply)", p, _HINT) from err
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as err:
        raise PathFormatError(f"not an occfuse path file ({err})", p, _HINT) from err
    if doc.get("format") != FORMAT or not isinstance(found, bool) or len(cells) != len(world):
        raise PathFormatError("not an occfuse path file (format, found or waypoints)", p, _HINT)
    if not np.isfinite(world).all():
        raise PathFormatError("waypoints hold NaN or infinite coordinates", p, _HINT)
    if found and len(cells) == 0:
        raise PathFormatError("found: true but no waypoints", p, _HINT)
    return PathFile(found, cells, world, doc)


def write_path_csv(
    path: StrPath, waypoints_m: NDArray[np.float64], overwrite: bool = False
) -> None:
    """Write ``x,y`` lines (metres, after an ``x,y`` header), atomically."""
    lines = ["x,y"] + [f"{x:.9g},{y:.9g}" for x, y in np.asarray(waypoints_m).reshape(-1, 2)]
    write_text_atomic(path, "\n".join(lines) + "\n", overwrite)


def read_path_csv(path: StrPath) -> NDArray[np.float64]:
    """Waypoints (n, 2) in metres from an ``x,y`` CSV."""
    p = Path(path)
    try:
        rows = p.read_text(encoding="utf-8").split()
        if not rows or rows[0] != "x,y":
            raise ValueError("no x,y header")
        return np.array([[float(v) for v in r.split(",")] for r in rows[1:]]).reshape(-1, 2)
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise PathFormatError(f"not an x,y path CSV ({err})", p, _HINT) from err


# --- images ------------------------------------------------------------------------------------


def overlay_pixels(
    occupancy: NDArray[np.floating], grid: PlanningGrid, cells: NDArray[np.int64]
) -> NDArray[np.uint8]:
    """BGR image rows (row 0 = lowest y, not flipped) of the grid, grown obstacles and path."""
    gray = np.rint(255.0 * (1.0 - np.asarray(occupancy, dtype=np.float64)))
    img = np.repeat(gray[..., None], 3, axis=2)
    grown = grid.blocked & ~grid.obstacles
    img[grown] = 0.5 * img[grown] + 0.5 * _TINT
    img = img.astype(np.uint8)
    if len(cells):
        img[cells[:, 0], cells[:, 1]] = _PATH
        img[cells[0, 0], cells[0, 1]] = _START
        img[cells[-1, 0], cells[-1, 1]] = _GOAL
    return img


def potential_pixels(log_u: NDArray[np.float64]) -> NDArray[np.uint8]:
    """Gray rows (not flipped): finite ``ln U`` scaled to 1..255, U = 0 black."""
    finite = np.isfinite(log_u)
    out = np.zeros(log_u.shape, np.uint8)
    if finite.any():
        lo, hi = float(log_u[finite].min()), float(log_u[finite].max())
        scaled = (log_u[finite] - lo) / (hi - lo) if hi > lo else np.ones(int(finite.sum()))
        out[finite] = np.rint(1.0 + 254.0 * scaled).astype(np.uint8)
    return out


def write_png(path: StrPath, rows: NDArray[np.uint8], overwrite: bool = False) -> None:
    """Write image rows (row 0 = lowest y) as a PNG with the top row the highest y."""
    ok, buffer = cv2.imencode(".png", np.ascontiguousarray(np.flipud(rows)))
    if not ok:  # pragma: no cover - OpenCV does not fail on a valid uint8 image
        raise OccfuseError("PNG encoding failed", path)
    write_bytes_atomic(path, buffer.tobytes(), overwrite)
