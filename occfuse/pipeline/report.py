"""The report of a pipeline run: Table I's analogue (``table.md``, ``table.csv``) and figures.

Built from every job's ``metrics.json`` (what ``occfuse evaluate`` wrote) and ``manifest.json``
(the plan's outcome), so a re-run that skipped every job still writes the
whole report. Figures: per situation a montage of every method's grid with its planned path over
the pattern's obstacles (like the paper's Figs. 12-13), cropped to the mapped area, with start,
goal, collisions and a legend; the potential field of the method with the best minimum safety
as a colour map on a log scale (Fig. 11); ``report.html``, the table beside the figures. Rows
that are rows of the paper's Table I show the paper's minimum beside ours, and the table counts
the cells whose verdict (the paper's criterion) agrees.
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


#: The paper's Table I: minimum / average safety (10 cm cells) by row label and column label.
PAPER_TABLE1: dict[str, dict[str, tuple[float, float]]] = {
    label: dict(zip(("normal env.", "doorways", "low obstacles"), cells, strict=True))
    for label, cells in {
        "sonar": ((7, 9.1290), (0, 9.1429), (5, 6.7500)),
        "laser": ((8, 9.2903), (7, 9.2857), (2, 5.2500)),
        "camera": ((6, 8.7419), (7, 8.4286), (6, 6.6250)),
        "sonar+laser, one grid": ((8, 9.3871), (7, 9.3571), (2, 5.1250)),
        "sonar+laser, one grid and filtration": ((8, 9.3871), (7, 9.3571), (4, 6.8750)),
        "sonar+laser, two grids": ((8, 9.3548), (0, 9.2143), (6, 7.2500)),
        "sonar+laser, two grids, different accuracy": ((8, 9.2903), (0, 9.0000), (6, 7.2500)),
        "sonar+laser, two grids and filtration": ((0, 9.0968), (6, 9.2857), (6, 7.2500)),
        "sonar+laser, two grids and filtration, different accuracy": (
            (6, 9.0645),
            (6, 9.2143),
            (6, 7.2500),
        ),
        "camera+sonar, one grid": ((8, 9.2258), (7, 9.0000), (7, 7.3750)),
        "camera+sonar, two grids": ((0, 9.0645), (0, 9.0714), (6, 7.1250)),
        "camera+sonar, two grids, different accuracy": ((6, 9.0000), (0, 8.9286), (6, 7.0000)),
    }.items()
}


def passes(min_cells: float | None, diameter_cells: float) -> bool:
    """The paper's criterion: a grid is usable when its path keeps the robot's diameter."""
    return min_cells is not None and min_cells >= diameter_cells - 1e-9


def agreement(
    pipe: Pipeline, records: list[dict[str, Any]]
) -> tuple[int, int, dict[tuple[str, str], bool]]:
    """Cells that agree with the paper's verdict (pass / fail), cells compared, per-cell flags.

    A cell is compared when its row label is a row of Table I and its situation's label one of
    the table's columns. ``no path`` and ``blocked`` fail, as the paper would score them 0.
    """
    ev = pipe.stages.evaluate
    diameter = 2.0 * ev.robot_radius / ev.cell_size
    flags: dict[tuple[str, str], bool] = {}
    for rec in records:
        label = pipe.inputs.situations[rec["situation"]].label or rec["situation"]
        paper = PAPER_TABLE1.get(rec["method"], {}).get(label)
        if paper is None or rec["failed"]:
            continue
        ours = passes(rec["min_safety_cells"] if rec["found"] else None, diameter)
        flags[(rec["method"], rec["situation"])] = ours == passes(paper[0], diameter)
    return sum(flags.values()), len(flags), flags


def _with_paper(
    pipe: Pipeline, rows: list[list[str]], flags: dict[tuple[str, str], bool]
) -> list[list[str]]:
    """The table's rows with the paper's minimum beside ours and the verdict's agreement."""
    sits = list(pipe.matrix.situations)
    out = []
    for m, row in zip(pipe.matrix.methods, rows, strict=True):
        cells = [row[0]]
        for s, text in zip(sits, row[1:], strict=True):
            label = pipe.inputs.situations[s].label or s
            paper = PAPER_TABLE1.get(m.label, {}).get(label)
            if paper is None or (m.label, s) not in flags:
                cells.append(text)
            else:
                mark = "=" if flags[(m.label, s)] else "≠"
                cells.append(f"{text} ({paper[0]:g} {mark})")
        out.append(cells)
    return out


def write_report(pipe: Pipeline, jobs: list[Job], out: Path) -> list[Path]:
    """Write ``table.md``, ``table.csv``, the figures and ``report.md``; return the files."""
    header, rows, records = table_rows(pipe, jobs)
    agree, compared, flags = agreement(pipe, records)
    rows = _with_paper(pipe, rows, flags)
    ev = pipe.stages.evaluate
    diameter = 2.0 * ev.robot_radius / ev.cell_size
    verdict = (
        [
            f"In brackets: the paper's minimum (Table I), `=` where our verdict agrees with the "
            f"paper's by its criterion (minimum >= the robot's diameter, {diameter:g} cells; "
            "`no path` and `blocked` fail), `≠` where it does not.",
            "",
            f"**Agreement with the paper: {agree} of {compared} cells.**",
            "",
        ]
        if compared
        else []
    )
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
        *verdict,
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
    figures = _figures(pipe, jobs, out)
    files += figures
    files.append(_report_page(pipe, lines, figures, out))
    return files


# --- figures -------------------------------------------------------------------------------------

_OCC, _FREE, _UNKNOWN = (40, 40, 40), (255, 255, 255), (185, 185, 185)  # BGR
_PATTERN, _PATH, _HIT = (90, 90, 235), (200, 90, 0), (0, 0, 230)
_START, _GOAL = (40, 170, 40), (200, 40, 200)
_TILE_PX = 220  # the longer side of a tile's map, about
_LEGEND = [
    ("occupied", _OCC),
    ("free", _FREE),
    ("unknown", _UNKNOWN),
    ("pattern obstacle", _PATTERN),
    ("path", _PATH),
    ("collision", _HIT),
    ("start", _START),
    ("goal", _GOAL),
]


def _load(path: Path | str) -> Any:
    try:
        return load_grid(path)
    except Exception:  # noqa: BLE001 - a failed job has no grid: no figure
        return None


def _path_world(job: Job) -> np.ndarray:
    try:
        doc = json.loads((Path(job.out_dir) / "path.json").read_text())
        return np.asarray(doc["waypoints"]["world_m"], float).reshape(-1, 2)
    except (OSError, ValueError, KeyError, TypeError):
        return np.zeros((0, 2))


def _crop(grid: Any, pattern: Any, job: Job, margin: int = 3) -> tuple[int, int, int, int]:
    """Rows and columns (r0, r1, c0, c1) to show: the building (the pattern's obstacles) with
    start and goal, or without a pattern the mapped (known) area. The same for every method of
    a situation, so the tiles share one scale."""
    pts = []
    if pattern is not None:
        pr, pc = np.nonzero(pattern.occupancy > 0.5)
        x, y = pattern.spec.cell_to_world(pr, pc)
        pts.append(grid.spec.world_to_cell(x, y))
    else:
        pts.append(np.nonzero(grid.occupancy != 0.5))
    for key in ("start", "goal"):
        if job.params.get(key) is not None:
            x, y = job.params[key]
            pts.append(grid.spec.world_to_cell(np.array([x]), np.array([y])))
    r = np.concatenate([np.asarray(p[0]) for p in pts])
    c = np.concatenate([np.asarray(p[1]) for p in pts])
    rows, cols = grid.spec.shape
    if r.size == 0:
        return 0, rows, 0, cols
    return (
        max(int(r.min()) - margin, 0),
        min(int(r.max()) + margin + 1, rows),
        max(int(c.min()) - margin, 0),
        min(int(c.max()) + margin + 1, cols),
    )


class _Canvas:
    """A cropped grid drawn at an integer scale, top row = highest y; world points onto it."""

    def __init__(
        self, rgb: np.ndarray, grid: Any, box: tuple[int, int, int, int], size: int = _TILE_PX
    ) -> None:
        r0, r1, c0, c1 = box
        self.grid, self.box = grid, box
        self.scale = max(1, round(size / max(r1 - r0, c1 - c0)))
        img = np.ascontiguousarray(np.flipud(rgb[r0:r1, c0:c1]))
        self.img = np.asarray(
            cv2.resize(img, None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_NEAREST),
            np.uint8,
        )

    def px(self, xy: np.ndarray) -> np.ndarray:
        """Pixel (x, y) of world points (n, 2), sub-cell exact."""
        spec, (_, r1, c0, _) = self.grid.spec, self.box
        res, (ox, oy) = spec.resolution_m, spec.origin_m
        col = (xy[:, 0] - ox) / res - c0
        row_from_top = r1 - (xy[:, 1] - oy) / res
        return np.rint(np.stack([col, row_from_top], 1) * self.scale).astype(np.int32)

    def path(self, xy: np.ndarray, colour: tuple[int, int, int]) -> None:
        if len(xy) > 1:
            cv2.polylines(
                self.img, [self.px(xy)], False, colour, max(1, self.scale // 2), cv2.LINE_AA
            )

    def marks(self, job: Job) -> None:
        for key, colour in (("start", _START), ("goal", _GOAL)):
            if job.params.get(key) is not None:
                ((x, y),) = self.px(np.asarray([job.params[key]], float))
                cv2.circle(self.img, (int(x), int(y)), max(3, self.scale), colour, -1, cv2.LINE_AA)
                cv2.circle(
                    self.img, (int(x), int(y)), max(3, self.scale), (0, 0, 0), 1, cv2.LINE_AA
                )


def _classes(grid: Any) -> np.ndarray:
    """Occupied / free / unknown colours (BGR) of a grid, rows as in the grid."""
    p = grid.occupancy
    img = np.empty((*p.shape, 3), np.uint8)
    img[:] = _UNKNOWN
    img[p > 0.65] = _OCC
    img[p < 0.35] = _FREE
    return img


def _pattern_onto(img: np.ndarray, grid: Any, pattern: Any) -> None:
    """Tint the pattern's obstacles onto ``img`` (rows as in ``grid``)."""
    rows, cols = np.nonzero(pattern.occupancy > 0.5)
    x, y = pattern.spec.cell_to_world(rows, cols)
    r, c = grid.spec.world_to_cell(x, y)
    ok = grid.spec.contains(r, c)
    img[r[ok], c[ok]] = (0.45 * img[r[ok], c[ok]] + 0.55 * np.array(_PATTERN)).astype(np.uint8)


def _collisions(xy: np.ndarray, pattern: Any, radius: float) -> np.ndarray:
    """Points of the path (sampled every half pattern cell) closer than ``radius`` to an
    obstacle of the pattern: where the robot would touch one."""
    if pattern is None or len(xy) < 2:
        return np.zeros((0, 2))
    from occfuse.core.evaluation import Clearance
    from occfuse.core.polyline import densify

    spec = pattern.spec
    pts = densify(xy, spec.resolution_m / 2.0)
    d = Clearance(pattern.occupancy > 0.5, spec.origin_m, spec.resolution_m).at(pts)
    return pts[d < radius - 1e-9]


def _label(img: np.ndarray, text: str) -> np.ndarray:
    """``img`` under ``text``, wrapped onto as many lines as the image's width needs."""
    font, size = cv2.FONT_HERSHEY_SIMPLEX, 0.4
    lines: list[str] = []
    for word in text.split(" "):
        trial = f"{lines[-1]} {word}" if lines else word
        if lines and cv2.getTextSize(trial, font, size, 1)[0][0] <= img.shape[1] - 6:
            lines[-1] = trial
        else:
            lines.append(word)
    bar = np.full((16 * len(lines) + 3, img.shape[1], 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(bar, line, (3, 13 + 16 * i), font, size, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([bar, img])


def _tile(job: Job, pattern: Any, label: str, radius: float, cell: str) -> np.ndarray | None:
    """One method's grid: cropped to the mapped area, with the pattern, path, collisions,
    start and goal, and its table cell under the title."""
    grid = _load(Path(job.out_dir) / "grid.npz")
    if grid is None:
        return None
    img = _classes(grid)
    if pattern is not None:
        _pattern_onto(img, grid, pattern)
    canvas = _Canvas(img, grid, _crop(grid, pattern, job))
    xy = _path_world(job)
    canvas.path(xy, _PATH)
    for x, y in canvas.px(_collisions(xy, pattern, radius)):
        cv2.circle(canvas.img, (int(x), int(y)), max(2, canvas.scale // 2 + 1), _HIT, -1)
    canvas.marks(job)
    return _label(canvas.img, f"{label}: {cell}")


def _legend(width: int) -> np.ndarray:
    """One strip naming the colours of the tiles."""
    bar = np.full((24, width, 3), 255, np.uint8)
    x = 6
    for name, colour in _LEGEND:
        cv2.rectangle(bar, (x, 6), (x + 12, 18), colour, -1)
        cv2.rectangle(bar, (x, 6), (x + 12, 18), (0, 0, 0), 1)
        cv2.putText(
            bar, name, (x + 16, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA
        )
        x += 16 + int(cv2.getTextSize(name, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)[0][0]) + 14
    return bar


def _sheet(tiles: list[np.ndarray], per_row: int = 4) -> np.ndarray:
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    padded = [
        cv2.copyMakeBorder(
            t, 0, h - t.shape[0] + 4, 0, w - t.shape[1] + 4, cv2.BORDER_CONSTANT, value=(255,) * 3
        )
        for t in tiles
    ]
    while len(padded) % per_row:
        padded.append(np.full_like(padded[0], 255))
    sheet = np.vstack([np.hstack(padded[i : i + per_row]) for i in range(0, len(padded), per_row)])
    legend = _legend(max(sheet.shape[1], 720))
    if legend.shape[1] > sheet.shape[1]:
        sheet = cv2.copyMakeBorder(
            sheet, 0, 0, 0, legend.shape[1] - sheet.shape[1], cv2.BORDER_CONSTANT, value=(255,) * 3
        )
    return np.vstack([sheet, legend])


def _potential_figure(job: Job, pattern: Any, label: str) -> np.ndarray | None:
    """The harmonic potential ``ln U`` of one job as a colour map (log scale: ``potential.png``
    holds ``ln U`` scaled to 1..255, 0 where U = 0), the grid's obstacles black, the path, the
    start and goal, and a colour bar."""
    grid = _load(Path(job.out_dir) / "grid.npz")
    raw = cv2.imread(str(Path(job.out_dir) / "potential.png"), cv2.IMREAD_GRAYSCALE)
    if grid is None or raw is None or raw.shape != grid.spec.shape:
        return None
    log_u = np.flipud(raw)  # rows as in the grid (row 0 = lowest y)
    img = np.asarray(cv2.applyColorMap(np.ascontiguousarray(log_u), cv2.COLORMAP_VIRIDIS))
    img[log_u == 0] = (70, 70, 70)  # U = 0: obstacles grown by the robot, cut-off space
    img[grid.occupancy > 0.65] = (0, 0, 0)
    if pattern is not None:
        _pattern_onto(img, grid, pattern)
    canvas = _Canvas(img, grid, _crop(grid, pattern, job), size=2 * _TILE_PX)
    canvas.path(_path_world(job), (255, 255, 255))
    canvas.marks(job)
    h = canvas.img.shape[0]
    ramp = np.linspace(255, 1, h).astype(np.uint8)[:, None].repeat(14, 1)
    bar = np.full((h, 96, 3), 255, np.uint8)
    bar[:, 4:18] = cv2.applyColorMap(np.ascontiguousarray(ramp), cv2.COLORMAP_VIRIDIS)
    font = cv2.FONT_HERSHEY_SIMPLEX
    for text, y in (("ln U high", 12), ("(goal)", 26), ("ln U low", h - 18), ("(far away)", h - 4)):
        cv2.putText(bar, text, (22, y), font, 0.36, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(bar, "log scale", (22, h // 2), font, 0.36, (0, 0, 0), 1, cv2.LINE_AA)
    swatch = bar[h // 2 + 10 : h // 2 + 22, 4:18]
    swatch[:] = (70, 70, 70)
    cv2.putText(bar, "U = 0", (22, h // 2 + 21), font, 0.36, (0, 0, 0), 1, cv2.LINE_AA)
    return _label(np.hstack([canvas.img, bar]), f"potential (eq. 27), {label}")


def _figures(pipe: Pipeline, jobs: list[Job], out: Path) -> list[Path]:
    files = []
    ev = pipe.stages.evaluate
    texts = {}
    _, rows, _ = table_rows(pipe, jobs)
    sits = list(pipe.matrix.situations)
    for m, row in zip(pipe.matrix.methods, rows, strict=True):
        for s, text in zip(sits, row[1:], strict=True):
            texts[(s, m.label)] = text
    for sname in pipe.matrix.situations:
        sit_jobs = [j for j in jobs if j.situation == sname]
        path_p = sit_jobs[0].inputs.get("pattern") if sit_jobs else None
        pattern = _load(path_p) if path_p is not None else None
        tiles = [
            t
            for j in sit_jobs
            if (
                t := _tile(
                    j,
                    pattern,
                    j.method["label"],
                    ev.robot_radius,
                    texts.get((sname, j.method["label"]), ""),
                )
            )
            is not None
        ]
        if tiles:
            path = check_contained(out / f"montage_{sname}.png", out)
            write_bytes_atomic(path, cv2.imencode(".png", _sheet(tiles))[1].tobytes())
            files.append(path)
        best = _best(sit_jobs)
        fig = _potential_figure(best, pattern, best.method["label"]) if best else None
        if fig is not None:
            path = check_contained(out / f"potential_{sname}.png", out)
            write_bytes_atomic(path, cv2.imencode(".png", fig)[1].tobytes())
            files.append(path)
    return files


def _report_page(pipe: Pipeline, lines: list[str], figures: list[Path], out: Path) -> Path:
    """``report.html``: the table (as in ``table.md``) and, per situation, its montage and
    potential side by side."""
    import html

    body: list[str] = []
    table: list[str] = []
    for line in lines:
        if line.startswith("|") and not line.startswith("|---"):
            cells = [html.escape(c.strip()) for c in line.strip().strip("|").split("|")]
            tag = "th" if not table else "td"
            table.append("<tr>" + "".join(f"<{tag}>{c}</{tag}>" for c in cells) + "</tr>")
        elif line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.strip() and not line.startswith("|"):
            text = html.escape(line).replace("**", "")
            body.append(f"<p>{text}</p>")
    names = {p.name for p in figures}
    figs = []
    for sname in pipe.matrix.situations:
        label = html.escape(pipe.inputs.situations[sname].label or sname)
        imgs = [
            f'<img src="{n}" alt="{n}">'
            for n in (f"montage_{sname}.png", f"potential_{sname}.png")
            if n in names
        ]
        if imgs:
            figs.append(f'<h2>{label}</h2><div class="row">{"".join(imgs)}</div>')
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>{html.escape(pipe.name)}</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; }}
table {{ border-collapse: collapse; font-size: 90%; }}
td, th {{ border: 1px solid #bbb; padding: 2px 6px; text-align: left; }}
.row {{ display: flex; gap: 1em; align-items: flex-start; flex-wrap: wrap; }}
.row img {{ max-width: 100%; height: auto; }}
</style></head><body>
{body[0] if body else ""}
<div class="row"><div><table>{"".join(table)}</table>{"".join(body[1:])}</div></div>
{"".join(figs)}
</body></html>
"""
    path = out / "report.html"
    write_text_atomic(path, page)
    return path


def _best(jobs: list[Job]) -> Job | None:
    scored = []
    for j in jobs:
        m = _metrics(j)
        s = (m or {}).get("safety") or {}
        if s.get("found"):
            scored.append((s["min_cells"], s["avg_cells"], j.name, j))
    return max(scored)[3] if scored else None
