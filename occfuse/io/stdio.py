"""``-`` as standard input or output, for shell pipelines.

A grid (``.npz``) or a path (``path.json``) can be read from standard input and written to
standard output by naming it ``-``. An input is read whole before it is used (MCAP logs cannot be
piped: they are read with seeks). An output is buffered in memory and written only after the
command's work succeeded, so a failing command writes nothing to the pipe. Binary data is never
written to a terminal, and standard input is read at most once per command.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable

from occfuse.errors import OccfuseError, UsageError

STDIO = "-"
"""The name that means standard input (for an input) or standard output (for an output)."""


def is_stdio(path: str | os.PathLike[str] | None) -> bool:
    """Whether ``path`` is ``-``."""
    return path is not None and os.fspath(path) == STDIO


def check_stdin_once(inputs: Iterable[str | os.PathLike[str] | None]) -> None:
    """Refuse a command that would read standard input (``-``) more than once.

    Raises
    ------
    UsageError
        ``-`` is among ``inputs`` twice or more.
    """
    if sum(is_stdio(p) for p in inputs) > 1:
        raise UsageError(
            "standard input (-) named twice", STDIO, "read at most one input from the pipe"
        )


def refuse_output_stdio(option: str, path: str | os.PathLike[str] | None, why: str) -> None:
    """Refuse ``-`` for an output that cannot go to standard output (``--png -``).

    Raises
    ------
    UsageError
        ``path`` is ``-``.
    """
    if is_stdio(path):
        raise UsageError(f"{option} - is not allowed ({why})", STDIO, f"give {option} a file name")


def check_binary_stdout(what: str) -> None:
    """Refuse to write binary ``what`` to standard output when it is a terminal.

    Raises
    ------
    UsageError
        Standard output is a terminal.
    """
    if sys.stdout.isatty():
        raise UsageError(
            f"will not write {what} to a terminal",
            STDIO,
            "pipe it into another command (| occfuse plan - ...) or give -o a file name",
        )


def read_stdin(what: str) -> bytes:
    """All of standard input, for ``what`` (say ``"a grid"``).

    Raises
    ------
    UsageError
        Standard input is a terminal (nothing is piped in).
    OccfuseError
        Standard input is empty.
    """
    stream = sys.stdin
    if stream is None or stream.isatty():
        raise UsageError(
            f"{what} from standard input (-), but nothing is piped in",
            STDIO,
            "pipe it in, e.g. occfuse build-grid LOG --sensor laser -o - | occfuse plan - ...",
        )
    data = stream.buffer.read() if hasattr(stream, "buffer") else stream.read().encode()
    if not data:
        raise OccfuseError(f"standard input is empty (expected {what})", STDIO)
    return bytes(data)


def write_stdout(data: bytes) -> None:
    """Write ``data`` to standard output and flush it.

    Raises
    ------
    OccfuseError
        The reader of the pipe went away before all was written.
    """
    try:
        out = sys.stdout.buffer
        out.write(data)
        out.flush()
    except BrokenPipeError as err:
        # the interpreter's own flush at exit would fail again: point stdout at nothing
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        raise OccfuseError(
            "standard output was closed before the output was written", STDIO
        ) from err
