"""The report of a pipeline run: Table I's analogue (``table.md``, ``table.csv``) and figures.

Built from every job's ``metrics.json`` (what ``occfuse evaluate`` wrote) and ``manifest.json``
(the plan's outcome), so a re-run that skipped every job still writes the
whole report. Figures: per situation a montage of every method's grid with its planned path over
the pattern's obstacles (like the paper's Figs. 12-13), and the potential field of the method
with the best minimum safety (Fig. 11).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from occfuse.io.atomic import check_contained, write_bytes_atomic, write_text_atomic
from occfuse.io.grids import load_grid
from occfuse.pipeline.config import Pipeline
from occfuse.pipeline.jobs import Job


def _metrics(job: Job) -> dict[str, Any] | None:
    """The job's evaluation and plan outcome; None for a job that failed or never ran."""
    folder = Path(job.out_dir)
    try:
        manifest = json.loads((folder / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    if manifest.get("status") != "ok":
        return None
    try:
        metrics = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        metrics = {}
    return {**metrics, "plan": manifest.get("plan") or {}}


def cell_text(m: dict[str, Any] | None, radius_cells: float) -> str:
    """One table cell: ``min / avg`` in cells; ``!`` marks a collision.

    ``no path``: start and goal not connected on the grid; ``blocked``: the grid puts an
    obstacle on the start or goal (within the robot radius); ``failed``: the job failed.
    """
    if m is None:
        return "failed"
    s = m.get("safety") or {}
    if not s.get("found"):
        return "blocked" if (m.get("plan") or {}).get("error") else "no path"
    # (null in metrics.json: no finite clearance, a pattern without any obstacle)
    lo = math.inf if s.get("min_cells") is None else s["min_cells"]
    avg = math.inf if s.get("avg_cells") is None else s["avg_cells"]
    flag = " !" if lo < radius_cells else ""
    return f"{lo:.1f} / {avg:.2f}{flag}"


def table_rows(
    pipe: Pipeline, jobs: list[Job]
) -> tuple[list[str], list[list[str]], list[dict[str, Any]]]:
    """Header, markdown rows and flat CSV records of the safety table."""
    ev = pipe.stages.evaluate
    radius_cells = ev.robot_radius / ev.cell_size
    by = {(j.situation, j.method["label"]): _metrics(j) for j in jobs}
    sits = list(pipe.matrix.situations)
    header = ["sensors and method", *[pipe.inputs.situations[s].label or s for s in sits]]
    rows, records = [], []
    for m in pipe.matrix.methods:
        rows.append([m.label, *[cell_text(by[(s, m.label)], radius_cells) for s in sits]])
        for s in sits:
            met = by[(s, m.label)] or {}
            saf, q = met.get("safety") or {}, met.get("grid_quality") or {}
            records.append(
                {
                    "method": m.label,
                    "fusion": m.method,
                    "sensors": "+".join(m.sensors),
                    "situation": s,
                    "found": saf.get("found"),
                    "min_safety_cells": saf.get("min_cells"),
                    "avg_safety_cells": saf.get("avg_cells"),
                    "min_safety_m": saf.get("min_m"),
                    "avg_safety_m": saf.get("avg_m"),
                    "collision": saf.get("collision"),
                    "below_diameter": saf.get("below_diameter"),
                    "path_length_m": saf.get("length_m"),
                    "plan_error": (met.get("plan") or {}).get("error"),
                    "f1": q.get("f1"),
                    "iou": q.get("iou"),
                    "kappa": q.get("kappa"),
                    "coverage": q.get("coverage"),
                    "obstacles_called_free": q.get("obstacles_called_free"),
                    "failed": met == {},
                }
            )
    return header, rows, records


def write_report(pipe: Pipeline, jobs: list[Job], out: Path) -> list[Path]:
    """Write ``table.md``, ``table.csv`` and the figures; return the files written."""
    header, rows, records = table_rows(pipe, jobs)
    ev = pipe.stages.evaluate
    lines = [
        f"# {pipe.name}",
        "",
        f"Path safety (eq. 28-29): minimum / average distance from the path to the nearest "
        f"pattern obstacle, in cells of {ev.cell_size:g} m. `!` marks a collision (minimum "
        f"below the robot radius, {ev.robot_radius:g} m = {ev.robot_radius / ev.cell_size:g} "
        "cells). `no path`: start and goal are not connected on the grid; `blocked`: the grid "
        "puts an obstacle on the start or the goal.",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
        *["| " + " | ".join(r) + " |" for r in rows],
        "",
    ]
    files = [out / "table.md", out / "table.csv"]
    write_text_atomic(files[0], "\n".join(lines))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(records[0]) if records else ["method"])
    writer.writeheader()
    for rec in records:
        writer.writerow(
            {
                k: ("" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
                for k, v in rec.items()
            }
        )
    write_text_atomic(files[1], buf.getvalue())
    files += _figures(pipe, jobs, out)
    return files


def _tile(job: Job, pattern_path: str | None, label: str) -> np.ndarray | None:
    try:
        grid = load_grid(Path(job.out_dir) / "grid.npz")
    except Exception:  # noqa: BLE001 - a failed job has no grid: no tile
        return None
    img = np.repeat(np.rint(255 * (1 - grid.occupancy))[..., None], 3, 2).astype(np.uint8)
    if pattern_path is not None:
        pattern = load_grid(pattern_path)
        rows, cols = np.nonzero(pattern.occupancy > 0.5)
        x, y = pattern.spec.cell_to_world(rows, cols)
        r, c = grid.spec.world_to_cell(x, y)
        ok = grid.spec.contains(r, c)
        img[r[ok], c[ok]] = (0.5 * img[r[ok], c[ok]] + (0, 0, 127)).astype(np.uint8)
    try:
        doc = json.loads((Path(job.out_dir) / "path.json").read_text())
        cells = np.asarray(doc["waypoints"]["cells"], int).reshape(-1, 2)
        img[cells[:, 0], cells[:, 1]] = (255, 80, 0)
    except (OSError, ValueError, KeyError):
        pass
    top_up = np.ascontiguousarray(np.flipud(img)).astype(np.uint8)
    scale = max(1, 240 // max(top_up.shape[:2]))
    top_up = np.asarray(
        cv2.resize(top_up, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST), np.uint8
    )
    bar = np.full((18, top_up.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, label[:48], (3, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([bar, top_up])


def _figures(pipe: Pipeline, jobs: list[Job], out: Path) -> list[Path]:
    files = []
    for sname in pipe.matrix.situations:
        sit_jobs = [j for j in jobs if j.situation == sname]
        pattern = sit_jobs[0].inputs.get("pattern") if sit_jobs else None
        tiles = [t for j in sit_jobs if (t := _tile(j, pattern, j.method["label"])) is not None]
        if tiles:
            h = max(t.shape[0] for t in tiles)
            w = max(t.shape[1] for t in tiles)
            tiles = [
                cv2.copyMakeBorder(
                    t,
                    0,
                    h - t.shape[0],
                    0,
                    w - t.shape[1] + 4,
                    cv2.BORDER_CONSTANT,
                    value=(255, 255, 255),
                )
                for t in tiles
            ]
            per_row = 4
            while len(tiles) % per_row:
                tiles.append(np.full_like(tiles[0], 255))
            sheet = np.vstack(
                [np.hstack(tiles[i : i + per_row]) for i in range(0, len(tiles), per_row)]
            )
            path = check_contained(out / f"montage_{sname}.png", out)
            write_bytes_atomic(path, cv2.imencode(".png", sheet)[1].tobytes())
            files.append(path)
        best = _best(sit_jobs)
        if best is not None and (Path(best.out_dir) / "potential.png").exists():
            path = check_contained(out / f"potential_{sname}.png", out)
            write_bytes_atomic(path, (Path(best.out_dir) / "potential.png").read_bytes())
            files.append(path)
    return files


def _best(jobs: list[Job]) -> Job | None:
    scored = []
    for j in jobs:
        m = _metrics(j)
        s = (m or {}).get("safety") or {}
        if s.get("found"):
            scored.append((s["min_cells"], s["avg_cells"], j.name, j))
    return max(scored)[3] if scored else None
