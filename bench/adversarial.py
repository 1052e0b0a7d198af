"""Issue 16's adversarial tries, re-run: each row of the table, a few tries each, counted.

Every try runs ``python -m occfuse`` in a fresh folder and checks what a user must see: the
exit code, one ``error:`` line (no internal error, no traceback, no control characters), no
file written or replaced outside the outputs, no temporary file left, and for bombs the time
and peak memory against a small valid input's. Prints a table of tries, held and failed per
row, and each failure.

Usage: ``python bench/adversarial.py [ROW ...]`` (from the repository root; needs
``/usr/bin/time``; the full-disk row needs root to mount a small tmpfs, else it is skipped).
"""

from __future__ import annotations

import gzip
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.support.hostile import mcap_bomb, npz_bomb  # noqa: E402

SAMPLES = ROOT / "sample_logs"
CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


@dataclass
class Run:
    rc: int
    out: str
    err: str
    secs: float
    rss_mb: float


def occfuse(*args: str, cwd: Path, timeout: float = 300) -> Run:
    """``python -m occfuse ARGS`` under /usr/bin/time (peak RSS)."""
    stats = cwd / ".time"
    t0 = time.perf_counter()
    done = subprocess.run(
        ["/usr/bin/time", "-f", "%M", "-o", str(stats), sys.executable, "-m", "occfuse", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=ENV,
        timeout=timeout,
    )
    secs = time.perf_counter() - t0
    rss = float(stats.read_text().split()[-1]) / 1024 if stats.exists() else 0.0
    stats.unlink(missing_ok=True)
    return Run(done.returncode, done.stdout, done.stderr, secs, rss)


def one_line(run: Run, codes: tuple[int, ...], *needles: str) -> str | None:
    """Why ``run`` is not a clean one-line error with one of ``codes`` (None: it is)."""
    if run.rc not in codes:
        return f"exit {run.rc}, want {codes}: {run.err.strip()[-300:]!r}"
    lines = [x for x in run.err.splitlines() if x.startswith("error: ")]
    if "internal error" in run.err or "Traceback" in run.err:
        return f"internal error: {run.err.strip()[-300:]!r}"
    if CONTROL.search(run.err):
        return "control characters on stderr"
    if run.rc != 0 and len(lines) != 1:
        return f"{len(lines)} error lines: {run.err.strip()[-300:]!r}"
    for needle in needles:
        if needle not in run.err:
            return f"{needle!r} not in {run.err.strip()[-300:]!r}"
    return None


def snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() if p.is_file() else b"<dir>"
        for p in sorted(folder.rglob("*"))
        if ".time" not in p.name
    }


def temporaries(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob(".*") if ".tmp" in p.name]


def pipeline(path: Path, situations: list[str], labels: list[str], **extra: object) -> Path:
    doc: dict = {
        "name": "adv",
        "inputs": {
            "situations": {
                s: {
                    "log": str(SAMPLES / "normal.mcap"),
                    "pattern": str(SAMPLES / "normal.pattern.npz"),
                    "start": [1.2, 5.2],
                    "goal": [5.2, 7.6],
                }
                for s in dict.fromkeys(situations)
            }
        },
        "stages": {"build-grid": {"resolution": 0.2}},
        "matrix": {
            "situations": situations,
            "methods": [{"label": x, "sensors": ["laser"]} for x in labels],
        },
    }
    for key, value in extra.items():
        section, _, name = key.partition("__")
        if name:
            doc.setdefault(section, {})[name.replace("_", "-")] = value
        else:
            doc[key] = value
    path.write_text(yaml.safe_dump(doc))
    return path


# --- the tries, by row ---------------------------------------------------------------------

Try = Callable[[Path], str | None]
TRIES: dict[int, list[tuple[str, Try]]] = {}


def attempt(row: int, name: str) -> Callable[[Try], Try]:
    def add(fn: Try) -> Try:
        TRIES.setdefault(row, []).append((name, fn))
        return fn

    return add


def _names(situations: list[str], labels: list[str], needle: str) -> Try:
    def go(tmp: Path) -> str | None:
        victim = tmp / "tmp" / "x" / "victim.png"
        victim.parent.mkdir(parents=True)
        victim.write_bytes(b"keep")
        work = tmp / "a" / "b" / "c" / "d"
        work.mkdir(parents=True)
        p = pipeline(work / "p.yaml", situations, labels)
        before = snapshot(tmp)
        run = occfuse("run", str(p), "-o", "OUT", cwd=work)
        why = one_line(run, (2,), needle)
        after = snapshot(tmp)
        if after != before:
            changed = sorted(set(after) ^ set(before)) or ["contents"]
            return f"files changed outside the pipeline file: {changed[:4]}"
        return why

    return go


for i, (sits, labels) in enumerate(
    [
        (["..", "s/../../../../tmp/x/victim"], ["montage_s"]),
        (["ok"], ["../x"]),
        (["a/../../b"], ["laser"]),
        (["ok"], ["..\\x"]),
    ]
):
    attempt(1, f"traversal {i}: {sits} x {labels}")(_names(sits, labels, "p.yaml"))

attempt(4, "labels a/b and a_b")(_names(["ok"], ["a/b", "a_b"], "path separator"))
attempt(4, "labels 'a b' and a_b")(_names(["ok"], ["a b", "a_b"], "same folder"))
attempt(4, "labels A_B and a_b")(_names(["ok"], ["A_B", "a_b"], "same folder"))
attempt(4, "a situation listed twice")(_names(["ok", "ok"], ["laser"], "listed twice"))
attempt(5, "'/' in a situation name")(_names(["a/b"], ["laser"], "path separator"))
attempt(5, "'\\' in a situation name")(_names(["a\\b"], ["laser"], "path separator"))
attempt(6, "'..' as a situation")(_names([".."], ["laser"], "cannot be a folder name"))
attempt(6, "'..' as a label")(_names(["ok"], [".."], "cannot be a folder name"))
attempt(6, "'.' as a label")(_names(["ok"], ["."], "cannot be a folder name"))
attempt(6, "'. ' sanitised to '.'")(_names(["ok"], [". "], "becomes the folder"))


def _bomb(command: str, **kw: object) -> Try:
    def go(tmp: Path) -> str | None:
        def args(log: Path) -> list[str]:
            extra = ["--sensor", "laser", "-o", "g.npz"] if command == "build-grid" else []
            return [command, str(log), *extra]

        ok = mcap_bomb(tmp / "ok.mcap", 1 << 20)
        base = occfuse(*args(ok), cwd=tmp)  # the same command on a 1 MB log: imports and all
        bomb = mcap_bomb(tmp / "bomb.mcap", **kw)  # type: ignore[arg-type]
        run = occfuse(*args(bomb), cwd=tmp)
        why = one_line(run, (1,), "bomb.mcap")
        extra_mb, extra_s = run.rss_mb - base.rss_mb, run.secs - base.secs
        if why is None and extra_mb > 100:
            why = f"{extra_mb:.0f} MB more than a 1 MB log"
        if why is None and extra_s > 0.5:
            why = f"{extra_s:.2f} s more than a 1 MB log"
        print(f"    {command} {kw}: exit {run.rc}, {extra_mb:+.0f} MB, {extra_s:+.2f} s")
        return why

    return go


attempt(2, "zstd 4 GiB chunk: info")(_bomb("info"))
attempt(2, "zstd 4 GiB chunk: build-grid")(_bomb("build-grid"))
attempt(2, "zstd chunk lying about its size")(_bomb("info", claimed=1000))
attempt(2, "lz4 17 MB chunk of 4 GiB")(_bomb("info", compression="lz4"))


def _terminate(
    args: list[str], outputs: list[str], delay: float, kill: int = signal.SIGTERM
) -> Try:
    def go(tmp: Path) -> str | None:
        for name in outputs:
            (tmp / name).write_bytes(b"old " + name.encode())
        before = snapshot(tmp)
        proc = subprocess.Popen(
            [sys.executable, "-m", "occfuse", *args, "--overwrite"],
            cwd=tmp,
            env=ENV,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(delay)
        proc.send_signal(kill)
        out, err = proc.communicate(timeout=120)
        if kill == signal.SIGKILL:  # the next run removes its stale temporaries
            run = occfuse(*args, "--overwrite", cwd=tmp)
            if run.rc != 0:
                return f"rerun after SIGKILL: exit {run.rc}: {run.err[-200:]!r}"
            left = temporaries(tmp)
            return f"temporaries left after the rerun: {left}" if left else None
        why = one_line(Run(proc.returncode, out, err, 0, 0), (143,), "error: terminated")
        left = temporaries(tmp)
        if why is None and left:
            why = f"temporaries left: {left}"
        if why is None and snapshot(tmp) != before:
            why = "outputs changed (want the old ones back)"
        return why

    return go


LOG = str(SAMPLES / "normal.mcap")
attempt(3, "SIGTERM build-grid")(
    _terminate(
        [
            "build-grid",
            LOG,
            "--sensor",
            "laser",
            "--sensor",
            "sonar",
            "--resolution",
            "0.02",
            "-o",
            "g.npz",
            "--png",
            "g.png",
        ],
        ["g.npz", "g.png"],
        1.5,
    )
)
attempt(3, "SIGTERM fuse")(
    _terminate(
        [
            "fuse",
            LOG,
            "--sensors",
            "sonar,laser",
            "--method",
            "two-grid",
            "-c",
            str(ROOT / "bench" / "fine-grid.yaml"),
            "-o",
            "f.npz",
            "--png",
            "f.png",
        ],
        ["f.npz", "f.png"],
        1.5,
    )
)
attempt(3, "SIGTERM simulate")(
    _terminate(
        ["simulate", str(ROOT / "configs/worlds/doorway.yaml"), "-o", "d.mcap"], ["d.mcap"], 1.5
    )
)
attempt(3, "SIGKILL build-grid, then rerun")(
    _terminate(
        ["build-grid", LOG, "--sensor", "laser", "--resolution", "0.02", "-o", "g.npz"],
        ["g.npz"],
        2.5,
        signal.SIGKILL,
    )
)


@attempt(3, "SIGTERM run --overwrite")
def _run_term(tmp: Path) -> str | None:
    p = pipeline(tmp / "p.yaml", ["a", "b"], ["laser", "sonar"])
    first = occfuse("run", str(p), "-o", "OUT", cwd=tmp)
    if first.rc != 0:
        return f"first run: exit {first.rc}: {first.err[-200:]!r}"
    before = snapshot(tmp / "OUT" / "jobs")
    shutil.rmtree(tmp / "OUT" / "cache")  # so that the jobs build their grids again
    proc = subprocess.Popen(
        [sys.executable, "-m", "occfuse", "run", str(p), "-o", "OUT", "--overwrite", "-j", "2"],
        cwd=tmp,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    manifests = [tmp / "OUT" / "jobs" / j / "manifest.json" for j in ("a/laser", "a/sonar")]
    deadline = time.monotonic() + 60
    while all(m.exists() for m in manifests) and time.monotonic() < deadline:
        time.sleep(0.05)  # until a job has started again (its manifest is removed then)
    time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    why = one_line(Run(proc.returncode, out, err, 0, 0), (143,), "error: terminated")
    if why is None and temporaries(tmp):
        why = f"temporaries left: {temporaries(tmp)}"
    after = snapshot(tmp / "OUT" / "jobs")
    for job in ("a/laser", "a/sonar", "b/laser", "b/sonar"):
        files = {k for k in after if k.startswith(job + "/")}
        done = f"{job}/manifest.json" in after
        mixed = [
            k
            for k in files
            if done and k in before and after[k] != before[k] and "manifest" not in k
        ]
        new_ok = done and after[f"{job}/manifest.json"] != before.get(f"{job}/manifest.json")
        if mixed and not new_ok and why is None:
            why = f"{job}: new files under the old manifest: {mixed}"
    return why


@attempt(7, "plan --safe-distance 1e20, exact")
def _safe_exact(tmp: Path) -> str | None:
    return _safe(tmp, "exact")


@attempt(7, "plan --safe-distance 1e20, fast")
def _safe_fast(tmp: Path) -> str | None:
    return _safe(tmp, "fast")


def _grid(tmp: Path) -> Path:
    occfuse("build-grid", LOG, "--sensor", "laser", "--resolution", "0.1", "-o", "g.npz", cwd=tmp)
    return tmp / "g.npz"


def _safe(tmp: Path, solver: str) -> str | None:
    g = _grid(tmp)
    run = occfuse(
        "plan",
        str(g),
        "--start",
        "1.2,5.2",
        "--goal",
        "5.2,7.6",
        "--safe-distance",
        "1e20",
        "--solver",
        solver,
        "-o",
        "p.json",
        cwd=tmp,
    )
    return one_line(run, (0, 3))


def _config(labels: list[dict], key: str, **stages: object) -> Try:
    def go(tmp: Path) -> str | None:
        p = pipeline(tmp / "p.yaml", ["ok"], ["x"])
        doc = yaml.safe_load(p.read_text())
        doc["matrix"]["methods"] = labels
        for k, v in stages.items():
            doc["stages"][k] = v
        p.write_text(yaml.safe_dump(doc))
        run = occfuse("run", str(p), "-o", "OUT", cwd=tmp)
        why = one_line(run, (2,), f"error: {p}: {key}")
        if why is None and (tmp / "OUT").exists():
            why = "OUT was created"
        return why

    return go


attempt(8, "method: magic-fusion")(
    _config(
        [{"label": "m", "sensors": ["laser"], "method": "magic-fusion"}], "matrix.methods[0].method"
    )
)
attempt(8, "sensors: [lidar]")(
    _config([{"label": "m", "sensors": ["lidar"]}], "matrix.methods[0].sensors[0]")
)
attempt(8, "resolution: -1")(
    _config(
        [{"label": "m", "sensors": ["laser"]}],
        "stages.build-grid.resolution",
        **{"build-grid": {"resolution": -1}},
    )
)
attempt(8, "solver: magic")(
    _config([{"label": "m", "sensors": ["laser"]}], "stages.plan.solver", plan={"solver": "magic"})
)
attempt(15, "methods: []")(_config([], "matrix.methods"))


def _full_disk(args: list[str], output: str) -> Try:
    def go(tmp: Path) -> str | None:
        disk = tmp / "disk"
        disk.mkdir()
        if subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(disk)], capture_output=True
        ).returncode:
            return "skip: cannot mount a tmpfs (not root)"
        try:
            run = occfuse(*[a.replace("DISK", str(disk)) for a in args], cwd=tmp)
            why = one_line(run, (1,), f"error: {disk}/{output}: cannot write: No space left")
            if why is None and list(disk.iterdir()):
                why = f"left on the disk: {[p.name for p in disk.iterdir()]}"
            return why
        finally:
            subprocess.run(["umount", str(disk)], check=False)

    return go


def _carmen(path: Path, n: int = 3000, extra: str = "") -> Path:
    with gzip.open(path, "wt") as f:
        for i in range(n):
            f.write(f"ODOM {i * 0.01} 0 0 0 0 0 {i * 0.1} host {i * 0.1}\n")
            f.write(
                "FLASER 10 "
                + " ".join(["1.0"] * 10)
                + f" {i * 0.01} 0 0 {i * 0.01} 0 0 {i * 0.1} host {i * 0.1}\n"
            )
        f.write(extra)
    return path


@attempt(9, "import carmen to a full disk")
def _carmen_full(tmp: Path) -> str | None:
    src = _carmen(tmp / "c.log.gz")
    return _full_disk(["import", "carmen", str(src), "-o", "DISK/c.mcap"], "c.mcap")(tmp)


attempt(9, "simulate to a full disk")(
    _full_disk(
        ["simulate", str(ROOT / "configs/worlds/doorway.yaml"), "-o", "DISK/d.mcap"], "d.mcap"
    )
)


@attempt(10, "ESC/BEL in a CARMEN message type")
def _escapes(tmp: Path) -> str | None:
    src = _carmen(tmp / "c.log.gz", 50, "\x1b]0;pwned\x07EVIL\x1b[2J 1 2 3\n\x9bBAD\x07 1\n")
    run = occfuse("import", "carmen", str(src), "-o", "c.mcap", cwd=tmp)
    return one_line(run, (0,), "\\x1b]0;pwned\\x07EVIL")


@attempt(10, "ESC in a pipeline's situation name")
def _escape_name(tmp: Path) -> str | None:
    return _names(["\x1b[2Jx"], ["laser"], "control character")(tmp)


def _long(args: list[str]) -> Try:
    def go(tmp: Path) -> str | None:
        return one_line(occfuse(*args, cwd=tmp), (2,), "too long")

    return go


attempt(11, "build-grid -o 300-byte name")(
    _long(["build-grid", LOG, "--sensor", "laser", "-o", "g" * 296 + ".npz"])
)
attempt(11, "build-grid -o 250-byte name (temporary over 255)")(
    _long(["build-grid", LOG, "--sensor", "laser", "-o", "g" * 246 + ".npz"])
)
attempt(11, "a 240-byte method label")(_names(["ok"], ["m" * 240], "longer than"))


def _deep(tmp: Path) -> tuple[Path, Path]:
    d = 20000
    conf = tmp / "deep.yaml"
    conf.write_text("a: " + "{b: " * d + "1" + "}" * d + "\n")
    grid = tmp / "map.yaml"
    grid.write_text(
        "image: x.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nx: " + "[" * d + "]" * d + "\n"
    )
    return conf, grid


attempt(12, "build-grid -c deep.yaml")(
    lambda tmp: one_line(
        occfuse(
            "build-grid", LOG, "--sensor", "laser", "-c", str(_deep(tmp)[0]), "-o", "g.npz", cwd=tmp
        ),
        (2,),
        "deep.yaml",
    )
)
attempt(12, "run deep.yaml")(
    lambda tmp: one_line(occfuse("run", str(_deep(tmp)[0]), cwd=tmp), (2,), "deep.yaml")
)
attempt(12, "plan on a deep map.yaml")(
    lambda tmp: one_line(
        occfuse(
            "plan", str(_deep(tmp)[1]), "--start", "0,0", "--goal", "1,1", "-o", "p.json", cwd=tmp
        ),
        (1,),
        "map.yaml",
    )
)


@attempt(13, "found: true without waypoints")
def _found(tmp: Path) -> str | None:
    g = _grid(tmp)
    occfuse("plan", str(g), "--start", "1.2,5.2", "--goal", "5.2,7.6", "-o", "p.json", cwd=tmp)
    doc = json.loads((tmp / "p.json").read_text())
    doc.update(found=True, waypoints={"world_m": [], "cells": []})
    (tmp / "p.json").write_text(json.dumps(doc))
    run = occfuse("evaluate", "p.json", "--pattern", str(SAMPLES / "normal.pattern.npz"), cwd=tmp)
    return one_line(run, (1, 2), "no waypoints")


for i, args in enumerate(
    [
        ["build-grid", LOG, "--sensor", "laser", "--resolution", "abc", "-o", "g.npz"],
        ["build-grid", LOG, "--sensor", "lidar", "-o", "g.npz"],
        ["build-grid", LOG, "--bogus"],
        ["plan"],
        ["plan", "g.npz", "--start", "x", "--goal", "1,1"],
        ["run", "p.yaml", "-j", "0"],
        ["nosuch"],
        ["build-grid", LOG, "--sensor", "laser", "--resolution", "nan", "-o", "g.npz"],
    ]
):
    attempt(14, f"usage {i}: {' '.join(args[:1] + args[2:])}")(
        lambda tmp, args=args: one_line(occfuse(*args, cwd=tmp), (2,), "--help")
    )


@attempt(14, "--help still works")
def _help(tmp: Path) -> str | None:
    run = occfuse("build-grid", "--help", cwd=tmp)
    return None if run.rc == 0 and run.out.startswith("Usage:") else f"exit {run.rc}"


@attempt(15, "a dangling symlink as -o")
def _dangling(tmp: Path) -> str | None:
    (tmp / "g.npz").symlink_to(tmp / "nowhere")
    why = one_line(
        occfuse("build-grid", LOG, "--sensor", "laser", "-o", "g.npz", cwd=tmp), (2,), "exists"
    )
    return why or (None if (tmp / "g.npz").is_symlink() else "the symlink was replaced")


@attempt(15, "--cells 1.5,2.5")
def _cells(tmp: Path) -> str | None:
    g = _grid(tmp)
    run = occfuse(
        "plan", str(g), "--start", "1.5,2.5", "--goal", "30,30", "--cells", "-o", "p.json", cwd=tmp
    )
    return one_line(run, (2,), "whole numbers")


@attempt(15, "scans sharing one stamp")
def _one_stamp(tmp: Path) -> str | None:
    from tests.support.logs import T0, scan_items, write_with_occfuse

    items = scan_items(40)
    same = [it._replace(value=_restamp(it.value, T0)) for it in items]
    write_with_occfuse(tmp / "s.mcap", same)
    (tmp / "c.yaml").write_text("laser: {mount: {x: 0}}\n")
    run = occfuse(
        "build-grid", "s.mcap", "--sensor", "laser", "-c", "c.yaml", "-o", "g.npz", cwd=tmp
    )
    why = one_line(run, (0,))
    return why or (None if "stamp" in run.err else f"no warning: {run.err.strip()[-200:]!r}")


def _restamp(value: object, stamp: int) -> object:
    import dataclasses

    if type(value).__name__ == "LaserScan":
        return dataclasses.replace(value, stamp_ns=stamp)  # type: ignore[type-var]
    return value


@attempt(15, "the 4 GB npz bomb")
def _npz(tmp: Path) -> str | None:
    npz_bomb(tmp / "bomb.npz")
    run = occfuse("plan", "bomb.npz", "--start", "0,0", "--goal", "1,1", "-o", "p.json", cwd=tmp)
    return one_line(run, (1,), "bomb.npz")


# --- the count -----------------------------------------------------------------------------


@dataclass
class Row:
    tries: int = 0
    held: int = 0
    failures: list[str] = field(default_factory=list)


def main(rows: list[int]) -> int:
    counts: dict[int, Row] = {}
    for row in sorted(TRIES):
        if rows and row not in rows:
            continue
        counts[row] = r = Row()
        for name, fn in TRIES[row]:
            tmp = Path(tempfile.mkdtemp(prefix=f"adv{row}-"))
            try:
                why = fn(tmp)
            except Exception as err:  # noqa: BLE001 - the bench's own failure counts too
                why = f"bench error: {type(err).__name__}: {err}"
            finally:
                subprocess.run(["umount", str(tmp / "disk")], capture_output=True, check=False)
                shutil.rmtree(tmp, ignore_errors=True)
            if why is not None and why.startswith("skip"):
                print(f"row {row:2}: SKIP {name}: {why}")
                continue
            r.tries += 1
            r.held += why is None
            if why is not None:
                r.failures.append(f"{name}: {why}")
            print(
                f"row {row:2}: {'held' if why is None else 'FAILED'} {name}"
                + (f": {why}" if why else "")
            )
            sys.stdout.flush()
    print("\n| row | tries | held | failed |\n|---|---|---|---|")
    for row, r in counts.items():
        print(f"| {row} | {r.tries} | {r.held} | {r.tries - r.held} |")
    total = sum(r.tries for r in counts.values())
    held = sum(r.held for r in counts.values())
    print(f"| all | {total} | {held} | {total - held} |")
    return 0 if held == total else 1


if __name__ == "__main__":
    raise SystemExit(main([int(a) for a in sys.argv[1:]]))
