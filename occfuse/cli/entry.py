"""The console script ``occfuse``: an interrupt while the command line is still loading exits 130.

Importing the commands (click, numpy, scipy, OpenCV) takes a moment, before
:mod:`occfuse.cli.main`'s error boundary exists. A KeyboardInterrupt raised in the middle of
those imports prints Python's traceback, or, when it lands in one of importlib's lock callbacks,
is swallowed ("Exception ignored in ...") and the command runs on. So while importing, Ctrl-C
only sets a flag; once the imports are done, a set flag ends the program with the same one line
as an interrupt anywhere else, and exit code 130. Nothing has been opened or written by then.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import NoReturn

_INTERRUPTED = "error: interrupted; no output was written\n"


def _leave() -> NoReturn:
    sys.stderr.write(_INTERRUPTED)
    sys.stderr.flush()
    os._exit(130)  # nothing to clean up yet, and no SystemExit for python -m to reinterpret


def main() -> None:
    """Load the command line and run it."""
    pressed: list[int] = []
    deferred = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    if deferred:  # (not where SIGINT is ignored, as for a background job)
        signal.signal(signal.SIGINT, lambda signum, frame: pressed.append(signum))
    try:
        from occfuse.cli.main import cli
    except KeyboardInterrupt:  # (raised by other means than the signal)
        _leave()
    finally:
        if deferred:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    if pressed:
        _leave()
    try:
        cli(prog_name="occfuse")
    except KeyboardInterrupt:  # outside a command (while parsing the options, or after)
        sys.stderr.write(_INTERRUPTED)
        raise SystemExit(130) from None
