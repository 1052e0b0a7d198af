"""The console script ``occfuse``: an interrupt while the command line is still loading exits 130.

Importing the commands (click, numpy, OpenCV) takes a moment, before :mod:`occfuse.cli.main`'s
error boundary exists; a Ctrl-C then would print Python's traceback. Here it prints the same one
line as an interrupt anywhere else. Nothing has been written yet at that point.
"""

from __future__ import annotations

import os
import sys

_INTERRUPTED = "error: interrupted; no output was written\n"


def main() -> None:
    """Load the command line and run it."""
    try:
        from occfuse.cli.main import cli
    except KeyboardInterrupt:
        # nothing is open or written yet: leave at once. (A SystemExit here can still end as
        # death by SIGINT under ``python -m``, when the interrupt landed in an extension's init.)
        sys.stderr.write(_INTERRUPTED)
        sys.stderr.flush()
        os._exit(130)
    try:
        cli(prog_name="occfuse")
    except KeyboardInterrupt:  # outside a command (while parsing the options, or after)
        sys.stderr.write(_INTERRUPTED)
        raise SystemExit(130) from None
