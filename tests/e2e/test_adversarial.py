"""Reliability round 2 (issue 16): what an adversarial user broke, one test per class.

Names in pipelines, config values, decompression limits, SIGTERM, stale temporary files,
escaped messages, OS errors naming their file, and click's usage errors as one line.
"""

from __future__ import annotations

import errno
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from occfuse.cli.main import cli
from occfuse.config import load_yaml
from occfuse.errors import (
    ConfigError,
    DecodeError,
    GridError,
    OccfuseError,
    UsageError,
    escape,
    short_repr,
)
from occfuse.io import atomic
from occfuse.io.mcap_container import MAX_CHUNK_BYTES, McapFile
from occfuse.pipeline.config import folder_name, load_pipeline
from tests.support.hostile import GIB, mcap_bomb, npz_bomb, png_bomb

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"
CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def pipeline_text(situations: dict[str, str], methods: list[dict], **stages: dict) -> str:
    """A pipeline file over the normal sample log, situations keyed by the given names."""
    doc = {
        "name": "adv",
        "inputs": {
            "situations": {
                name: {
                    "log": str(SAMPLES / "normal.mcap"),
                    "start": [1.2, 5.2],
                    "goal": [5.2, 7.6],
                }
                for name in situations
            }
        },
        "stages": {k.replace("_", "-"): v for k, v in stages.items()},
        "matrix": {"situations": list(situations.values()), "methods": methods},
    }
    return yaml.safe_dump(doc)


def one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert "internal error" not in stderr and "Traceback" not in stderr, stderr
    assert not CONTROL.search(stderr), stderr
    return lines[0]


# --- rows 1, 4, 5, 6, 11: names become folders by one rule ---------------------------------


@FAST
@given(st.text(min_size=0, max_size=120))
def test_a_name_is_one_folder_inside_the_jobs_folder_or_refused(name: str) -> None:
    root = Path("/tmp/out/jobs")
    try:
        folder = folder_name(name, "key")
    except ConfigError as err:
        assert not CONTROL.search(str(err))
        return
    assert folder not in ("", ".", "..") and "/" not in folder and "\\" not in folder
    assert (root / folder).resolve().parent == root.resolve()
    assert len(folder.encode()) <= 100


@FAST
@given(st.lists(st.text(min_size=1, max_size=12), min_size=2, max_size=4))
def test_names_that_clash_after_sanitising_are_refused(tmp_path_factory, labels: list[str]) -> None:
    tmp = tmp_path_factory.mktemp("clash")
    methods = [{"label": label, "sensors": ["laser"]} for label in labels]
    path = tmp / "p.yaml"
    path.write_text(pipeline_text({"s": "s"}, methods))
    try:
        load_pipeline(path)
    except ConfigError:
        return
    folders = [folder_name(label, "k").casefold() for label in labels]
    assert len(set(folders)) == len(folders)


@pytest.mark.parametrize(
    ("situations", "labels", "message"),
    [
        (
            {"..": "..", "s/../../../../tmp/x/victim": "s/../../../../tmp/x/victim"},
            ["montage_s"],
            "'..' cannot be a folder name",
        ),
        ({"s/../../v": "s/../../v"}, ["laser"], "path separator"),
        ({"ok": "ok"}, ["a/b", "a_b"], "path separator"),
        ({"ok": "ok"}, ["a b", "a_b"], "become the same folder"),
        ({"ok": "ok"}, ["..", "x"], "cannot be a folder name"),
        ({"ok": "ok"}, ["x" * 300], "longer than 100 bytes"),
        ({"ok": "ok"}, ["bell\x07"], "control character"),
    ],
)
def test_bad_names_stop_the_run_before_anything_is_written(
    tmp_path: Path, situations: dict[str, str], labels: list[str], message: str
) -> None:
    victim = tmp_path / "x" / "victim.png"
    victim.parent.mkdir()
    victim.write_bytes(b"keep")
    path = tmp_path / "p.yaml"
    path.write_text(pipeline_text(situations, [{"label": x, "sensors": ["laser"]} for x in labels]))
    out = tmp_path / "o" / "out"
    result = CliRunner().invoke(cli, ["run", str(path), "-o", str(out)])
    assert result.exit_code == 2
    line = one_error_line(result.stderr)
    assert message in line and "p.yaml" in line
    assert not out.parent.exists() and victim.read_bytes() == b"keep"


def test_a_situation_listed_twice_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    text = pipeline_text({"a": "a"}, [{"label": "laser", "sensors": ["laser"]}])
    path.write_text(text.replace("situations:\n  - a", "situations:\n  - a\n  - a"))
    with pytest.raises(ConfigError, match=r"matrix.situations\[1\]: 'a' is listed twice"):
        load_pipeline(path)


def test_an_output_path_outside_the_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    with pytest.raises(UsageError, match="outside the output folder"):
        atomic.check_contained(tmp_path / "out" / ".." / "victim.png", tmp_path / "out")
    (tmp_path / "out" / "link").symlink_to(tmp_path)
    with pytest.raises(UsageError, match="outside the output folder"):
        atomic.check_contained(tmp_path / "out" / "link" / "v.png", tmp_path / "out")
    assert atomic.check_contained(tmp_path / "out" / "a.png", tmp_path / "out")


def test_an_output_name_over_255_bytes_is_a_usage_error(tmp_path: Path) -> None:
    out = tmp_path / ("g" * 300 + ".npz")
    result = CliRunner().invoke(
        cli, ["build-grid", str(SAMPLES / "normal.mcap"), "--sensor", "laser", "-o", str(out)]
    )
    assert result.exit_code == 2
    assert "name too long" in one_error_line(result.stderr)


# --- rows 8, 13, 15: config values checked up front -------------------------------------------


@pytest.mark.parametrize(
    ("method", "stages", "key"),
    [
        (
            {"label": "m", "sensors": ["laser"], "method": "magic-fusion"},
            {},
            "matrix.methods[0].method",
        ),
        ({"label": "m", "sensors": ["lidar"]}, {}, "matrix.methods[0].sensors[0]"),
        ({"label": "m", "sensors": []}, {}, "matrix.methods[0].sensors"),
        (
            {"label": "m", "sensors": ["laser"]},
            {"build_grid": {"resolution": -1}},
            "stages.build-grid.resolution",
        ),
        ({"label": "m", "sensors": ["laser"]}, {"plan": {"solver": "magic"}}, "stages.plan.solver"),
        ({"label": "m", "sensors": ["laser"]}, {"plan": {"path": "smooth"}}, "stages.plan.path"),
        (
            {"label": "m", "sensors": ["laser"]},
            {"plan": {"safe_distance": -1}},
            "stages.plan.safe_distance",
        ),
        ({"label": "m", "sensors": ["laser"]}, {"fuse": {"threshold": 7}}, "stages.fuse"),
        (
            {"label": "m", "sensors": ["laser"]},
            {"evaluate": {"cell_size": 0}},
            "stages.evaluate.cell_size",
        ),
        (
            {"label": "m", "sensors": ["laser"]},
            {"build_grid": {"config": {"laser": {"bogus": 1}}}},
            "stages.build-grid.config.laser.bogus",
        ),
    ],
)
def test_bad_config_values_are_exit_2_naming_file_and_key(
    tmp_path: Path, method: dict, stages: dict, key: str
) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(pipeline_text({"s": "s"}, [method], **stages))
    result = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2
    line = one_error_line(result.stderr)
    assert line.startswith(f"error: {path}: ") and key in line
    assert not (tmp_path / "out").exists()


def test_no_methods_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(pipeline_text({"s": "s"}, []))
    with pytest.raises(ConfigError, match=r"matrix\.methods: empty"):
        load_pipeline(path)


_SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-5, 5), st.floats(allow_nan=True), st.text(max_size=8)
)
_YAML = st.recursive(
    _SCALARS,
    lambda kids: (
        st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=8), kids, max_size=3)
    ),
    max_leaves=12,
)


@FAST
@given(
    method=_YAML,
    sensors=_YAML,
    resolution=_YAML,
    plan=st.dictionaries(
        st.sampled_from(["robot_radius", "safe_distance", "solver", "x"]), _YAML, max_size=3
    ),
)
def test_any_yaml_shape_is_accepted_or_a_config_error(
    tmp_path_factory, method, sensors, resolution, plan
) -> None:
    path = tmp_path_factory.mktemp("shape") / "p.yaml"
    methods = [{"label": "m", "sensors": sensors, "method": method}]
    path.write_text(
        pipeline_text({"s": "s"}, methods, build_grid={"resolution": resolution}, plan=plan)
    )
    try:
        load_pipeline(path)
    except ConfigError as err:
        assert not CONTROL.search(str(err))


def test_deeply_nested_yaml_is_a_config_error(tmp_path: Path) -> None:
    deep = tmp_path / "deep.yaml"
    deep.write_text("a: " + "{b: " * 20000 + "1" + "}" * 20000 + "\n")
    with pytest.raises(ConfigError, match="nested too deeply"):
        load_yaml(deep)
    map_yaml = tmp_path / "map.yaml"
    map_yaml.write_text("image: x.pgm\nx: " + "[" * 20000 + "]" * 20000 + "\n")
    from occfuse.io.grids import load_grid

    with pytest.raises(GridError, match="nested too deeply") as info:
        load_grid(map_yaml)
    assert info.value.path == str(map_yaml)


def test_a_found_path_without_waypoints_is_refused(tmp_path: Path) -> None:
    from occfuse.io.paths import PathFormatError, read_path_json

    grid = tmp_path / "g.npz"
    CliRunner().invoke(
        cli,
        [
            "build-grid",
            str(SAMPLES / "normal.mcap"),
            "--sensor",
            "laser",
            "--resolution",
            "0.2",
            "-o",
            str(grid),
        ],
    )
    path = tmp_path / "p.json"
    result = CliRunner().invoke(
        cli, ["plan", str(grid), "--start", "1.2,5.2", "--goal", "5.2,7.6", "-o", str(path)]
    )
    assert result.exit_code in (0, 3), result.stderr
    doc = json.loads(path.read_text())
    doc.update(found=True, waypoints={"world_m": [], "cells": []})
    path.write_text(json.dumps(doc))
    with pytest.raises(PathFormatError, match="found: true but no waypoints"):
        read_path_json(path)


# --- rows 2, 15: decompression and allocation limits ------------------------------------------

_RSS = """
import resource, sys, time
from pathlib import Path
from occfuse.errors import OccfuseError
from occfuse.io.logs import LogReader
{load}
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
try:
    {call}
    status = "ok"
except OccfuseError as err:
    status = str(err)
dt = time.perf_counter() - t0
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print((after - before) // 1024, round(dt, 3), status)
"""


def _measure(load: str, call: str) -> tuple[int, float, str]:
    """Extra peak memory (MB), seconds and outcome of ``call`` in a fresh interpreter."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", _RSS.format(load=load, call=call)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    mb, secs, status = done.stdout.split(" ", 2)
    return int(mb), float(secs), status.strip()


@pytest.mark.parametrize(
    ("kind", "claimed"),
    [("zstd", None), ("zstd", 1000), ("zstd", MAX_CHUNK_BYTES)],
)
def test_an_mcap_bomb_is_refused_fast_in_little_memory(
    tmp_path: Path, kind: str, claimed: int | None
) -> None:
    bomb = mcap_bomb(tmp_path / "bomb.mcap", 4 * GIB, claimed, kind)
    assert bomb.stat().st_size < 200_000
    mb, secs, status = _measure(
        "import occfuse.io.mcap_container, zstandard",
        f"list(LogReader(Path({str(bomb)!r})).read())",
    )
    assert "bomb.mcap" in status and "chunk" in status, status
    assert mb < 100 + (2 * MAX_CHUNK_BYTES >> 20 if claimed == MAX_CHUNK_BYTES else 0)
    assert secs < (5.0 if claimed == MAX_CHUNK_BYTES else 0.5)


@pytest.mark.slow
def test_an_lz4_bomb_is_refused(tmp_path: Path) -> None:
    bomb = mcap_bomb(tmp_path / "lz4.mcap", 4 * GIB, None, "lz4")
    mb, secs, status = _measure("import lz4.frame", f"list(LogReader(Path({str(bomb)!r})).read())")
    assert "claims" in status and mb < 100 and secs < 0.5


def test_salvage_skips_a_bomb(tmp_path: Path) -> None:
    bomb = mcap_bomb(tmp_path / "bomb.mcap")
    f = McapFile(bomb, salvage=True)
    assert list(f.messages(None, None, None)) == []
    assert len(f.report.bad_chunks) == 1


def test_an_npz_bomb_names_the_file(tmp_path: Path) -> None:
    bomb = npz_bomb(tmp_path / "bomb.npz")
    mb, secs, status = _measure(
        "from occfuse.io.grids import load_grid", f"load_grid({str(bomb)!r})"
    )
    assert status.startswith(str(bomb)) and "claims 4294967296 bytes" in status
    assert mb < 100 and secs < 0.5


def test_an_image_bomb_is_refused_from_its_header(tmp_path: Path) -> None:
    from occfuse.imaging import decode_image, imdecode_quiet
    from occfuse.types import Image

    data = png_bomb(tmp_path / "b.png", 30000, 30000).read_bytes()
    t0 = time.perf_counter()
    with pytest.raises(DecodeError, match="claims 30000x30000 pixels"):
        decode_image(Image(stamp_ns=1, frame_id="camera", encoding="png", data=data))
    assert imdecode_quiet(np.frombuffer(data, np.uint8), 0) is None
    assert time.perf_counter() - t0 < 0.5


# --- rows 3, 15: SIGTERM, stale temporaries, a dangling symlink ------------------------------


def _occfuse(*args: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "occfuse", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        **kw,
    )


@pytest.mark.slow
def test_sigterm_rolls_back_like_ctrl_c(tmp_path: Path) -> None:
    grid, png = tmp_path / "g.npz", tmp_path / "g.png"
    args = [
        "build-grid",
        str(SAMPLES / "normal.mcap"),
        "--sensor",
        "laser",
        "--sensor",
        "sonar",
        "--resolution",
        "0.02",
        "-o",
        str(grid),
        "--png",
        str(png),
    ]
    grid.write_bytes(b"old grid")
    png.write_bytes(b"old png")
    proc = _occfuse(*args, "--overwrite")
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert one_error_line(err) == "error: terminated; no output was written"
    assert grid.read_bytes() == b"old grid" and png.read_bytes() == b"old png"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.npz", "g.png"]


def test_stale_temporaries_of_the_outputs_are_removed(tmp_path: Path) -> None:
    target = tmp_path / "g.npz"
    stale = [tmp_path / ".g.npz.ab12_xyz.tmp.npz", tmp_path / ".g.npz.zz99aa00.bak.tmp"]
    kept = [
        tmp_path / ".g.npz.notours.tmp.npz",  # not mkstemp's 8 characters
        tmp_path / ".h.npz.ab12cdef.tmp.npz",  # another output's
        tmp_path / ".g.npz.new12345.tmp.npz",  # newer than this process: maybe another's
    ]
    for p in stale + kept:
        p.write_bytes(b"x")
    old = atomic.PROCESS_START - 60
    for p in stale + kept[:2]:
        os.utime(p, (old, old))
    os.utime(kept[2], (atomic.PROCESS_START + 60, atomic.PROCESS_START + 60))
    atomic.write_bytes_atomic(target, b"new")
    assert target.read_bytes() == b"new"
    assert all(not p.exists() for p in stale) and all(p.exists() for p in kept)


def test_a_dangling_symlink_output_is_not_replaced(tmp_path: Path) -> None:
    link = tmp_path / "g.npz"
    link.symlink_to(tmp_path / "nowhere")
    result = CliRunner().invoke(
        cli, ["build-grid", str(SAMPLES / "normal.mcap"), "--sensor", "laser", "-o", str(link)]
    )
    assert result.exit_code == 2 and "output exists" in one_error_line(result.stderr)
    assert link.is_symlink()


# --- rows 9, 10: OS errors name their file; quoted content is escaped -------------------------


def test_a_full_disk_names_the_output(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "out.bin"
    with pytest.raises(OccfuseError) as info, atomic.atomic_path(target) as tmp:
        raise OSError(errno.ENOSPC, "No space left on device")
    assert info.value.path == str(target) and "No space left" in info.value.what
    assert not target.exists() and not tmp.exists()


def test_a_full_disk_during_import_names_the_output(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from occfuse.io import log_writer

    src = tmp_path / "c.log"
    src.write_text("ODOM 0 0 0 0 0 0 1.0 host 1.0\nODOM 1 0 0 0 0 0 2.0 host 2.0\n")

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(log_writer.LogWriter, "write", full)
    out = tmp_path / "c.mcap"
    result = CliRunner().invoke(cli, ["import", "carmen", str(src), "-o", str(out)])
    assert result.exit_code == 1
    line = one_error_line(result.stderr)
    assert line.startswith(f"error: {out}: cannot write: No space left") and "c.log" not in line


@FAST
@given(st.text(max_size=40))
def test_messages_never_carry_control_characters(text: str) -> None:
    assert not CONTROL.search(escape(text))
    assert not CONTROL.search(short_repr(text))
    assert not CONTROL.search(str(OccfuseError(text, text, text)))


def test_carmen_unknown_types_are_escaped(tmp_path: Path) -> None:
    src = tmp_path / "c.log"
    src.write_text(
        "ODOM 0 0 0 0 0 0 1.0 host 1.0\n"
        "FLASER 3 1 1 1 0 0 0 0 0 0 1.0 host 1.0\n"
        "\x1b]0;pwned\x07EVIL\x1b[2J 1 2\n"
    )
    result = CliRunner().invoke(cli, ["import", "carmen", str(src), "-o", str(tmp_path / "c.mcap")])
    assert result.exit_code == 0, result.stderr
    assert "\x1b" not in result.stderr and "\x07" not in result.stderr
    assert "\\x1b]0;pwned\\x07EVIL" in result.stderr


# --- rows 7, 14, 15: option values --------------------------------------------------------------


@pytest.fixture(scope="module")
def small_grid(tmp_path_factory: pytest.TempPathFactory) -> Path:
    grid = tmp_path_factory.mktemp("grid") / "g.npz"
    result = CliRunner().invoke(
        cli,
        [
            "build-grid",
            str(SAMPLES / "normal.mcap"),
            "--sensor",
            "laser",
            "--resolution",
            "0.1",
            "-o",
            str(grid),
        ],
    )
    assert result.exit_code == 0, result.stderr
    return grid


@pytest.mark.parametrize("solver", ["exact", "fast"])
def test_a_huge_safe_distance_plans(tmp_path: Path, small_grid: Path, solver: str) -> None:
    result = CliRunner().invoke(
        cli,
        [
            "plan",
            str(small_grid),
            "--start",
            "1.2,5.2",
            "--goal",
            "5.2,7.6",
            "--safe-distance",
            "1e20",
            "--solver",
            solver,
            "-o",
            str(tmp_path / "p.json"),
        ],
    )
    assert result.exit_code in (0, 3), result.stderr
    assert "internal error" not in result.stderr


def test_fractional_cells_are_refused(tmp_path: Path, small_grid: Path) -> None:
    result = CliRunner().invoke(
        cli,
        [
            "plan",
            str(small_grid),
            "--start",
            "1.5,2.5",
            "--goal",
            "3,3",
            "--cells",
            "-o",
            str(tmp_path / "p.json"),
        ],
    )
    assert result.exit_code == 2
    assert "whole numbers" in one_error_line(result.stderr)


_OPTION_CASES = [
    ["build-grid", "LOG", "--sensor", "{v}", "-o", "g.npz"],
    ["build-grid", "LOG", "--sensor", "laser", "--resolution", "{v}", "-o", "g.npz"],
    ["plan", "g.npz", "--start", "{v}", "--goal", "1,1"],
    ["plan", "g.npz", "--start", "1,1", "--goal", "1,1", "--robot-radius", "{v}"],
    ["run", "p.yaml", "-j", "{v}"],
    ["fuse", "LOG", "--sensors", "laser,sonar", "--method", "{v}", "-o", "f.npz"],
]


@FAST
@given(case=st.sampled_from(_OPTION_CASES), value=st.text(max_size=12))
def test_bad_option_values_are_one_line(case: list[str], value: str) -> None:
    if value in ("laser", "sonar", "camera") or re.fullmatch(r"\s*[0-9.e+]+\s*", value):
        return  # perhaps a valid value
    args = [a.replace("{v}", value) for a in case]
    args = [str(SAMPLES / "normal.mcap") if a == "LOG" else a for a in args]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 2, (args, result.stderr)
    one_error_line(result.stderr)


@pytest.mark.parametrize(
    "args",
    [["plan"], ["build-grid", "--bogus"], ["nosuch"], ["info"], ["import", "carmen"], ["-x"]],
)
def test_usage_errors_are_one_line(args: list[str]) -> None:
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 2
    line = one_error_line(result.stderr)
    assert "--help" in line


@pytest.mark.parametrize("args", [["--help"], ["plan", "--help"], ["import", "carmen", "-h"]])
def test_help_still_works(args: list[str]) -> None:
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0 and result.stdout.startswith("Usage: ")
