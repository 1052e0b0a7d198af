"""One exception hierarchy for occfuse.

Every error a user can cause is an :class:`OccfuseError`. The CLI turns it into one line on
stderr, ``error: <file>: <what> (<what to do>)``, and the exit code of its class. Anything else
that escapes is a bug and shows a traceback under ``-v``.

Exit codes: 0 success; 1 data or processing error; 2 usage or configuration error;
3 ``plan`` found no path.
"""

from __future__ import annotations

import reprlib
from os import PathLike
from typing import Any

EXIT_OK = 0
EXIT_DATA = 1
EXIT_USAGE = 2
EXIT_NO_PATH = 3
EXIT_INTERRUPTED = 130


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
        return text if not self.hint else f"{text} ({self.hint})"


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 2, 4, 4, 4
_REPR.maxstring, _REPR.maxother = 30, 30


def short_repr(value: Any, width: int = 40) -> str:
    """``repr(value)`` cut to ``width`` characters, for messages.

    Bounded in time as well as in length: a YAML document of aliases (``&a [*b, *b, ...]``)
    is tiny as text but exponentially large as a nested list, and plain ``repr`` would walk it
    all.
    """
    text = _REPR.repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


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
