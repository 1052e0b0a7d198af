"""Start-up stays light: ``--version`` and every ``--help`` load no numerical or log library.

A laser or sonar ``build-grid`` loads no scipy either (25 MB of build-grid's peak memory, which
issue 18 bounds), nor mcap's writer without ``--mcap-out``.

Each command line runs in a fresh interpreter (``occfuse.cli.entry.main``, as the console script
does), which then reports the heavy libraries in ``sys.modules``. This checks what is imported,
not how long it takes; ``bench/startup.py`` measures the time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from occfuse.cli.main import cli

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "scipy", "cv2", "mcap", "rosbags")

PROBE = f"""\
import json, sys
sys.argv = ["occfuse", *sys.argv[1:]]
from occfuse.cli.entry import main
try:
    main()
except SystemExit:
    pass
sys.stdout.flush()
print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]), file=sys.stderr)
"""


def help_lines() -> list[list[str]]:
    """``--version``, ``--help`` and ``CMD [SUB] --help`` for every command of the group."""
    lines: list[list[str]] = [["--version"], ["--help"]]

    def walk(group: click.Group, prefix: list[str]) -> None:
        for name in sorted(group.commands):
            lines.append([*prefix, name, "--help"])
            sub = group.commands[name]
            if isinstance(sub, click.Group):
                walk(sub, [*prefix, name])

    walk(cli, [])
    return lines


def params() -> list[object]:
    return [pytest.param(line, id=" ".join(line)) for line in help_lines()]


def run_probe(probe: str, args: list[str]) -> subprocess.CompletedProcess[str]:
    """``probe`` in a fresh interpreter with occfuse's checkout first on the path."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    return subprocess.run(
        [sys.executable, "-c", probe, *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def loaded_heavy(args: list[str]) -> list[str]:
    done = run_probe(PROBE, args)
    assert done.stdout.strip(), done.stderr  # it printed its help or version
    loaded: list[str] = json.loads(done.stderr.strip().splitlines()[-1])
    return loaded


def test_every_command_is_listed() -> None:
    lines = {" ".join(line) for line in help_lines()}
    assert {"fuse --help", "calibrate distortion --help", "import carmen --help"} <= lines


@pytest.mark.parametrize("args", params())
def test_help_and_version_load_no_heavy_library(args: list[str]) -> None:
    assert loaded_heavy(args) == []


def test_the_method_choices_are_the_method_table() -> None:
    """``--method`` is checked against the table (a light module the CLI imports at start-up)."""
    from occfuse.core.fusion.methods import METHODS

    result = CliRunner().invoke(cli, ["fuse", "a.npz", "b.npz", "--method", "nope", "-o", "f.npz"])
    assert result.exit_code == 2
    assert all(f"'{name}'" in result.stderr for name in METHODS), result.stderr
    help_text = CliRunner().invoke(cli, ["fuse", "--help"]).output
    assert all(name in help_text for name in METHODS) and "{" not in help_text


BUILD_PROBE = """\
import json, sys
sys.argv = ["occfuse", *sys.argv[1:]]
from occfuse.cli.entry import main
try:
    main()
except SystemExit as exc:
    assert not exc.code, exc.code
print(json.dumps([m for m in ("scipy", "mcap.writer") if m in sys.modules]), file=sys.stderr)
"""


@pytest.mark.parametrize("sensor", ["laser", "sonar"])
def test_a_laser_or_sonar_build_loads_no_scipy(sensor: str, tmp_path: Path) -> None:
    log = ROOT / "sample_logs" / "normal.mcap"
    args = ["build-grid", str(log), "--sensor", sensor, "-o", str(tmp_path / "g.npz")]
    done = run_probe(BUILD_PROBE, args)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stderr.strip().splitlines()[-1]) == [], done.stderr
    assert (tmp_path / "g.npz").is_file()
