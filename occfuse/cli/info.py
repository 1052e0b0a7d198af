"""``occfuse info``: what is in a log."""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING, Any

import click

from occfuse.cli.options import json_opt, log_arg, salvage_opt
from occfuse.cli.progress import progress

if TYPE_CHECKING:
    from occfuse.stages.info import LogInfo


_UNREAD = " (not read unless the config names it)"  # a topic build-grid leaves out


@click.command(
    epilog="""\b
Examples:
  occfuse info sample_logs/normal.mcap
  occfuse info my_bag/ --json | jq '.topics[].topic'
  occfuse info damaged.mcap --salvage
"""
)
@log_arg
@json_opt
@salvage_opt
def info(log: str, as_json: bool, salvage: bool) -> None:
    """Topics, types, counts, time span and rate per topic, frames, the TF tree, and the pose
    source and sensor mounts build-grid would use.

    LOG is an .mcap file, a rosbag2 folder (MCAP or sqlite3 storage) or a ROS 1 .bag. This is
    the first thing to run on your own log: it shows the topic names a build config's
    laser.topic, sonar.topic, poses.topic and camera.topic take, and which topics build-grid
    reads without them.
    """
    from occfuse.io import jsonout
    from occfuse.stages.info import log_info

    with progress("scanning log") as update:
        summary = log_info(log, salvage=salvage, progress=update)
    if as_json:
        click.echo(jsonout.dumps(summary.to_dict(), indent=2))
        return
    _print_table(summary)


def _fmt_rate(rate: float) -> str:
    return "-" if math.isnan(rate) else f"{rate:.2f}"


def _fmt_time(ns: int | None) -> str:
    return "-" if ns is None else f"{ns / 1e9:.3f}"


def _print_table(s: LogInfo) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 160)
    d: dict[str, Any] = s.to_dict()
    dur = d["duration_s"]
    console.print(
        f"[bold]{s.path}[/bold]  {s.size_bytes / 1e6:.2f} MB  profile {s.profile or '-'}  "
        f"{s.message_count} messages  "
        f"{'-' if dur is None else f'{dur:.3f} s'} "
        f"({_fmt_time(s.start_ns)} .. {_fmt_time(s.end_ns)})"
    )
    table = Table(title=None)
    for col, justify in [
        ("topic", "left"),
        ("type", "left"),
        ("kind", "left"),
        ("count", "right"),
        ("rate Hz", "right"),
        ("frames", "left"),
    ]:
        table.add_column(col, justify=justify)  # type: ignore[arg-type]
    for t in s.topics:
        frames = ", ".join(t.frames[:4]) + (f" +{len(t.frames) - 4}" if len(t.frames) > 4 else "")
        table.add_row(t.topic, t.type, t.kind or "-", str(t.count), _fmt_rate(t.rate_hz), frames)
    console.print(table)
    if s.static_transforms:
        st = Table(title="static transforms")
        for col in ("parent", "child", "x", "y", "z", "yaw deg"):
            st.add_column(col)
        for tr in s.static_transforms:
            x, y, z = tr["translation"]
            st.add_row(
                tr["parent"],
                tr["child"],
                f"{x:.3f}",
                f"{y:.3f}",
                f"{z:.3f}",
                f"{tr['yaw_deg']:.2f}",
            )
        console.print(st)
    if s.tf_tree:
        tf = Table(title="TF tree")
        for col in ("parent", "child", "kind", "rate Hz"):
            tf.add_column(col)
        for e in s.tf_tree:
            rate = "-" if e["rate_hz"] is None else f"{e['rate_hz']:.2f}"
            tf.add_row(e["parent"], e["child"], "static" if e["static"] else "dynamic", rate)
        console.print(tf)
    console.print(f"frames: {', '.join(s.frames) or '-'}")
    p = s.pose_source
    console.print(f"poses (build-grid's default): {p.get('text') or p.get('error') or '-'}")
    by_topic: dict[str, list[dict[str, Any]]] = {}
    for m in s.mounts:
        by_topic.setdefault(m["topic"], []).append(m)
    for topic, rows in by_topic.items():
        bad = [m for m in rows if "mount" not in m]
        if len(rows) > 3 and not bad:  # a sonar ring: one line
            frames = f"{rows[0]['frame']} .. {rows[-1]['frame']}"
            unread = "" if rows[0].get("read", True) else _UNREAD
            console.print(f"mounts of {topic}: {len(rows)} frames ({frames}), all found{unread}")
            continue
        for m in rows:
            where = m.get("mount")
            at = (
                f"x {where['x']:.3f} y {where['y']:.3f} yaw {math.degrees(where['yaw']):.2f} deg"
                if where
                else m.get("error", "-")
            )
            if where and where.get("upside_down"):
                at += " upside down (its scans are mapped mirrored)"
            if where and "pitch" in where:  # a camera: its height and downward pitch too
                at += f" z {where['z']:.3f} pitch {math.degrees(where['pitch']):.2f} deg down"
            unread = "" if m.get("read", True) else _UNREAD
            console.print(f"mount of {m['frame']} ({topic}): {at}{unread}")
    if s.salvage:
        console.print(f"[yellow]salvage:[/yellow] {s.salvage}")
