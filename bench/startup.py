"""Benchmark: how long the ``occfuse`` command line takes to start.

Times, as the best of ``--repeat`` runs of a subprocess (wall time), the baseline
``python -c "import click, rich.console, yaml"`` (the libraries every command needs) and then
``occfuse --version``, ``occfuse --help`` and ``occfuse CMD --help`` for every command and
subcommand (found by walking the click group). For each it prints the time, the ratio to the
baseline and which heavy libraries (numpy, scipy, cv2, mcap, rosbags) the command loaded, from
one extra run that reports ``sys.modules`` at exit. Target: every ratio <= 2 and no heavy
library loaded. Measures and prints; never fails on time.

The commands run as the console script ``occfuse`` when it is installed beside the interpreter,
else as ``python -m occfuse``. Run from the worktree whose code you mean to time:

``PYTHONPATH=. python bench/startup.py [--repeat 7]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.timing import best_of  # noqa: E402

HEAVY = ("numpy", "scipy", "cv2", "mcap", "rosbags")
BASELINE = "import click, rich.console, yaml"

# Runs the command line in-process and writes the heavy modules it loaded to stderr, last line.
_PROBE = f"""\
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


def _env() -> dict[str, str]:
    """The environment with this worktree first on ``PYTHONPATH``."""
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    return {**os.environ, "PYTHONPATH": path}


def occfuse_argv() -> list[str]:
    """The console script, or ``python -m occfuse`` when it is not installed."""
    script = Path(sys.executable).with_name("occfuse")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "occfuse"]


def command_lines() -> list[list[str]]:
    """``--version``, ``--help`` and ``CMD [SUB] --help`` for every command of the group."""
    import click

    from occfuse.cli.main import cli

    lines: list[list[str]] = [["--version"], ["--help"]]

    def walk(group: click.Group, prefix: list[str]) -> None:
        for name in sorted(group.commands):
            cmd = group.commands[name]
            lines.append([*prefix, name, "--help"])
            if isinstance(cmd, click.Group):
                walk(cmd, [*prefix, name])

    walk(cli, [])
    return lines


def wall_time(argv: list[str], repeat: int) -> float:
    """Best-of-``repeat`` wall time of running ``argv`` to its end, in seconds."""
    env = _env()

    def run() -> None:
        subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    return best_of(run, repeat)


def heavy_modules(args: list[str]) -> list[str]:
    """The heavy libraries ``occfuse ARGS`` has loaded when it ends."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, *args],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        check=False,
    )
    loaded: list[str] = json.loads(out.stderr.strip().splitlines()[-1])
    return loaded


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs per command (best is kept)")
    args = parser.parse_args()
    base = wall_time([sys.executable, "-c", BASELINE], args.repeat)
    head = f"{'command':42s} {'time s':>7s} {'ratio':>6s}  heavy modules loaded"
    print(head)
    print("-" * len(head))
    print(f"{'python -c ' + repr(BASELINE):42s} {base:7.3f} {1.0:6.2f}")
    exe = occfuse_argv()
    worst = 0.0
    for line in command_lines():
        t = wall_time([*exe, *line], args.repeat)
        worst = max(worst, t / base)
        loaded = heavy_modules(line)
        label = "occfuse " + " ".join(line)
        print(f"{label:42s} {t:7.3f} {t / base:6.2f}  {', '.join(loaded) or '-'}")
    print(f"worst ratio {worst:.2f} (target <= 2); runner: {' '.join(exe)}")


if __name__ == "__main__":
    main()
