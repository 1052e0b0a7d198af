"""The console script ``occfuse``: an interrupt anywhere is one line on stderr and exit 130.

The commands register with click, the standard library and light constant modules only
(``tests/test_startup.py``); numpy, scipy, OpenCV and the log libraries are imported inside the
command functions. So a Ctrl-C almost always lands inside :mod:`occfuse.cli.main`'s error
boundary, which prints the one line, removes the outputs written so far and exits 130. What is
left for this module:

* Ctrl-C while :mod:`occfuse.cli.main` itself loads (a few tens of milliseconds): the one line
  and ``os._exit(130)``. Nothing is open or written yet, and no SystemExit is raised, which
  ``python -m`` could still turn into death by SIGINT when the interrupt landed in an
  extension's initialisation.
* Ctrl-C between the two, outside any command: the one line and exit 130 (while the options
  are parsed, the group in :mod:`occfuse.cli.main` does the same).
* A KeyboardInterrupt raised inside a callback that Python runs on its own (a weakref callback
  such as the one importlib uses to clean up its module locks, or a ``__del__``) cannot
  propagate: Python prints "Exception ignored in ..." and the command runs on (seen once in
  CI, during the imports, which now happen inside the commands). The ``sys.unraisablehook``
  installed here raises the interrupt again in the main thread, by
  :func:`_thread.interrupt_main` from a timer thread 10 ms later (done at once, the new
  interrupt would land in the hook itself and be ignored too), so that it ends the command
  like any other. Should it land in such a callback again, the hook runs again.
"""

from __future__ import annotations

import _thread
import os
import sys

_INTERRUPTED = "error: interrupted; no output was written\n"


def _leave() -> None:
    """The one line and exit code 130, at once (never returns)."""
    sys.stderr.write(_INTERRUPTED)
    sys.stderr.flush()
    os._exit(130)  # nothing to clean up yet, and no SystemExit for python -m to reinterpret


def raise_swallowed_interrupts() -> None:
    """Install a ``sys.unraisablehook`` that raises an ignored KeyboardInterrupt again.

    Any other unraisable exception goes to the hook that was installed before.
    """
    previous = sys.unraisablehook

    def hook(unraisable: sys.UnraisableHookArgs) -> None:
        if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
            import threading

            again = threading.Timer(0.01, _thread.interrupt_main)  # once the hook has returned
            again.daemon = True
            again.start()
        else:
            previous(unraisable)

    sys.unraisablehook = hook


def main() -> None:
    """Load the command line and run it."""
    raise_swallowed_interrupts()
    try:
        from occfuse.cli.main import cli
    except KeyboardInterrupt:
        _leave()
    try:
        cli(prog_name="occfuse")
    except KeyboardInterrupt:  # outside the group (just before or after it runs)
        sys.stderr.write(_INTERRUPTED)
        raise SystemExit(130) from None
