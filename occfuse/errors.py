"""One exception hierarchy for occfuse.

Every error a user can cause is an :class:`OccfuseError`. The CLI turns it into one line on
stderr, ``error: <file>: <what> (<what to do>)``, and the exit code of its class. Anything else
that escapes is a bug and shows a traceback under ``-v``.

Exit codes: 0 success; 1 data or processing error; 2 usage or configuration error;
3 ``plan`` found no path.
"""

from __future__ import annotations

import errno
import re
import reprlib
from os import PathLike
from typing import Any

EXIT_OK = 0
EXIT_DATA = 1
EXIT_USAGE = 2
EXIT_NO_PATH = 3
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM, what a shell reports for a process ended by SIGTERM


class OccfuseError(Exception):
    """Base of all errors a user can cause; carries the file, the problem and a hint.

    Parameters
    ----------
    what
        What is wrong, one line.
    path
        The file (or topic, or key) the problem is in, if any.
    hint
        What the user can do about it, if anything useful can be said.
    """

    exit_code = EXIT_DATA

    def __init__(
        self, what: str, path: str | PathLike[str] | None = None, hint: str | None = None
    ) -> None:
        self.what = " ".join(str(what).split())
        self.path = None if path is None else str(path)
        self.hint = None if hint is None else " ".join(str(hint).split())
        super().__init__(str(self))

    def __str__(self) -> str:
        text = self.what if self.path is None else f"{self.path}: {self.what}"
        return escape(text if not self.hint else f"{text} ({self.hint})")


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 2, 4, 4, 4
_REPR.maxstring, _REPR.maxother = 30, 30


_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def escape(text: str) -> str:
    """``text`` with every control character (C0, DEL, C1, line and bidi controls) written as
    an escape (``\\x1b``, ``\\u202e``), so that content quoted from a log or config file
    cannot move the cursor, ring the bell or retitle the terminal it is printed on."""
    return _CONTROL.sub(lambda m: _escaped(m.group()), str(text))


def _escaped(char: str) -> str:
    code = ord(char)
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def short_repr(value: Any, width: int = 40) -> str:
    """``repr(value)`` cut to ``width`` characters, for messages; control characters escaped.

    Bounded in time as well as in length: a YAML document of aliases (``&a [*b, *b, ...]``)
    is tiny as text but exponentially large as a nested list, and plain ``repr`` would walk it
    all.
    """
    text = escape(_REPR.repr(value))
    return text if len(text) <= width else text[: width - 3] + "..."


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread by the CLI's handler: handled as Ctrl-C is (outputs
    rolled back, temporary files removed, queued jobs cancelled), reported as "terminated"
    with exit code 143."""


class UsageError(OccfuseError):
    """The command line asks for something impossible (exit code 2)."""

    exit_code = EXIT_USAGE


class ConfigError(UsageError):
    """A configuration file or value is invalid (exit code 2)."""


class OutputExistsError(UsageError):
    """An output file exists and ``--overwrite`` was not given (exit code 2)."""


class TopicNotFoundError(UsageError):
    """A requested topic is not in the log; the message lists the alternatives (exit code 2)."""


class LogFormatError(OccfuseError):
    """A log file is unreadable, truncated, corrupted or of an unsupported kind."""


class DecodeError(LogFormatError):
    """A message could not be decoded with its schema."""


class PoseLookupError(OccfuseError):
    """No pose can be given for a timestamp (outside the track or in a gap)."""


class GridError(OccfuseError):
    """A grid file is unreadable or invalid, or two grids do not fit together."""


class NoPathError(OccfuseError):
    """The planner found no path (exit code 3)."""

    exit_code = EXIT_NO_PATH


_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS}
"""OS errors that only writing raises: a full disk or quota, a file too large, a read-only
file system. They are the output's fault whatever the call that raised them."""


def os_error(
    err: OSError, path: str | PathLike[str] | None = None, doing: str = ""
) -> OccfuseError:
    """An :class:`OccfuseError` for ``err`` that names the file it happened to.

    The file is ``err.filename`` when the OS gave one, else ``path``; ``doing`` ("cannot
    write", "cannot read") starts the message. A name too long is a usage error (exit 2),
    anything else a data error (exit 1).
    """
    name = err.filename if err.filename is not None else path
    reason = err.strerror or type(err).__name__
    what = f"{doing}: {reason}" if doing else reason
    hints = {
        errno.ENOSPC: "free some space or write elsewhere",
        errno.EDQUOT: "free some space or write elsewhere",
        errno.EROFS: "write to a writable folder",
        errno.EACCES: "check the file's permissions",
        errno.EPERM: "check the file's permissions",
        errno.ENAMETOOLONG: "use a shorter name (at most 255 bytes per path component)",
    }
    cls = UsageError if err.errno == errno.ENAMETOOLONG else OccfuseError
    return cls(what, name, hints.get(err.errno or 0))


class OutputWriteError(OccfuseError, OSError):
    """An output could not be written (a full disk, a missing folder, no permission). Also an
    ``OSError`` (with its ``errno`` and ``strerror``), so that code wrapping the OS errors of a
    write in an error of its own still sees one."""

    def __init__(self, err: OSError, path: str | PathLike[str]) -> None:
        named = os_error(err, path, "cannot write")
        OccfuseError.__init__(self, named.what, path, named.hint)
        self.errno, self.strerror = err.errno, err.strerror


def is_write_error(err: OSError) -> bool:
    """Whether ``err`` can only have come from writing (a full disk, a read-only file system)."""
    return err.errno in _WRITE_ERRNOS
