"""Atomic output files: written to a temporary name beside the target, renamed on success.

A command that fails or is interrupted leaves neither a partial file nor a stray temporary one.
Inside an :func:`output_group` (the CLI opens one around each command) the outputs of a whole
command are all or nothing: if it fails after some of them were renamed into place, those are
removed again and any file they replaced is restored.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from occfuse.errors import OutputExistsError, UsageError


def _file_mode() -> int:
    """The mode a new file gets under the process umask (mkstemp alone gives 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def check_outputs(paths: Iterable[str | os.PathLike[str] | None], overwrite: bool) -> None:
    """Refuse, before any work is done, outputs that exist (without ``overwrite``) or clash.

    Raises
    ------
    OutputExistsError
        An output exists and ``overwrite`` is false.
    UsageError
        The same output is named twice, or its folder does not exist.
    """
    seen: set[Path] = set()
    for raw in paths:
        if raw is None:
            continue
        path = Path(raw)
        resolved = path.resolve()
        if resolved in seen:
            raise UsageError("output named twice", path, "give each output its own name")
        seen.add(resolved)
        if path.exists() and not overwrite:
            raise OutputExistsError("output exists", path, "pass --overwrite to replace it")
        if not resolved.parent.is_dir():
            raise UsageError("output folder does not exist", path.parent, "create it first")


@contextlib.contextmanager
def atomic_paths(
    paths: Iterable[str | os.PathLike[str]], overwrite: bool = True
) -> Iterator[list[Path]]:
    """Yield temporary paths beside each of ``paths``; on success all are renamed into place.

    Used for outputs that belong together (``map.yaml`` and its ``.pgm``): either all of them
    appear or none does. Each temporary keeps its target's suffix, so libraries that choose a
    format by suffix (OpenCV, numpy) write the right one.
    """
    targets = [Path(p) for p in paths]
    for target in targets:
        if target.exists() and not overwrite:
            raise OutputExistsError("output exists", target, "pass --overwrite to replace it")
    tmps: list[Path] = []
    try:
        for target in targets:
            fd, name = tempfile.mkstemp(
                prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent
            )
            os.close(fd)
            tmps.append(Path(name))
        yield tmps
        mode = _file_mode()
        for tmp, target in zip(tmps, targets, strict=True):
            os.chmod(tmp, mode)
            _commit(tmp, target)
    except BaseException:
        for tmp in tmps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``."""
    with atomic_paths([path], overwrite) as (tmp,):
        yield tmp


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes, overwrite: bool = True) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path, overwrite) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: str | os.PathLike[str], text: str, overwrite: bool = True) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"), overwrite)


# --- all or nothing over a whole command --------------------------------------------------------


class OutputGroup:
    """The outputs committed while the group is active, so that a failed command can undo them.

    Each entry is a target, the hard link keeping the file it replaced (None when there was
    none, or the file system cannot link) and whether the target existed before.
    """

    def __init__(self) -> None:
        self._done: list[tuple[Path, Path | None, bool]] = []
        self.pid = os.getpid()  # a forked worker inherits the context, not the group

    def add(self, target: Path, backup: Path | None, existed: bool) -> None:
        """Record a target just renamed into place."""
        self._done.append((target, backup, existed))

    def rollback(self) -> None:
        """Remove the outputs written so far and restore the files they replaced, newest first.

        A replaced file that could not be kept (no hard links) stays replaced.
        """
        while self._done:
            target, backup, existed = self._done.pop()
            with contextlib.suppress(OSError):
                if backup is not None:
                    os.replace(backup, target)
                elif not existed:
                    target.unlink()

    def release(self) -> None:
        """Keep the outputs: drop the copies of the files they replaced."""
        while self._done:
            _target, backup, _existed = self._done.pop()
            if backup is not None:
                with contextlib.suppress(OSError):
                    backup.unlink()


_GROUP: contextvars.ContextVar[OutputGroup | None] = contextvars.ContextVar(
    "occfuse_output_group", default=None
)


@contextlib.contextmanager
def output_group() -> Iterator[OutputGroup]:
    """Collect the outputs committed inside; call ``rollback()`` on the group to undo them.

    Whatever is not rolled back when the block ends is kept.
    """
    group = OutputGroup()
    token = _GROUP.set(group)
    try:
        yield group
    finally:
        _GROUP.reset(token)
        group.release()


def _commit(tmp: Path, target: Path) -> None:
    """Rename ``tmp`` onto ``target``; inside a group, keep what it replaces until the end."""
    group = _GROUP.get()
    if group is None or group.pid != os.getpid():
        os.replace(tmp, target)
        return
    existed, backup = target.exists(), None
    if existed:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".bak.tmp", dir=target.parent)
        os.close(fd)
        backup = Path(name)
        try:
            backup.unlink()
            os.link(target, backup)  # the old file lives on under the backup name
        except OSError:
            backup = None
    try:
        os.replace(tmp, target)
    except BaseException:
        if backup is not None:
            with contextlib.suppress(OSError):
                backup.unlink()
        raise
    group.add(target, backup, existed)
