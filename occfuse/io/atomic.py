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
import re
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from occfuse.errors import (
    OccfuseError,
    OutputExistsError,
    OutputWriteError,
    UsageError,
    is_write_error,
    os_error,
)

PROCESS_START = time.time()
"""When this process (near enough) started: a temporary file older than this is not its own."""

MAX_NAME_BYTES = 255 - 24
"""The longest output file name: the file system's 255 bytes per name, less what a temporary
name adds (a dot, 8 random characters, ``.tmp`` or ``.bak.tmp`` and the suffix again)."""

_TMP_RANDOM = "[a-z0-9_]{8}"  # what tempfile.mkstemp puts between prefix and suffix


def _file_mode() -> int:
    """The mode a new file gets under the process umask (mkstemp alone gives 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def check_outputs(
    paths: Iterable[str | os.PathLike[str] | None],
    overwrite: bool,
    inputs: Iterable[str | os.PathLike[str] | None] = (),
) -> None:
    """Refuse, before any work is done, outputs that exist (without ``overwrite``) or clash.

    ``inputs`` are the files the command reads (``-`` and None skipped): no output may be one.

    Raises
    ------
    OutputExistsError
        An output exists and ``overwrite`` is false.
    UsageError
        The same output is named twice, an output is an input, or is not a regular file (a
        device or FIFO: outputs are replaced whole by a rename, which would replace the device
        node itself), or its folder does not exist.
    """
    read: set[Path] = set()
    for raw in inputs:
        if raw is not None and str(raw) != "-":
            with contextlib.suppress(OSError, RuntimeError, ValueError):
                read.add(Path(raw).resolve())
    seen: set[Path] = set()
    for raw in paths:
        if raw is None:
            continue
        path = Path(raw)
        check_name(path)
        try:
            resolved = path.resolve()
        except (OSError, RuntimeError) as err:  # a symlink loop
            raise UsageError(f"cannot resolve the output path ({err})", path) from err
        if resolved in seen:
            raise UsageError("output named twice", path, "give each output its own name")
        seen.add(resolved)
        if resolved in read:
            raise UsageError("output is also an input", path, "write it to another file")
        if os.path.exists(path) and not os.path.isfile(path):
            raise UsageError(
                "output exists and is not a regular file (a folder, device or FIFO)",
                path,
                "name a file; standard output is -, where the option allows it",
            )
        if os.path.lexists(path) and not overwrite:  # a dangling symlink counts as existing
            raise OutputExistsError("output exists", path, "pass --overwrite to replace it")
        if not resolved.parent.is_dir():
            raise UsageError("output folder does not exist", path.parent, "create it first")


def check_name(path: Path) -> None:
    """Refuse an output whose file name (or a folder's) is longer than the file system allows.

    Raises
    ------
    UsageError
        A path component over :data:`MAX_NAME_BYTES` bytes.
    """
    for part in (path.name, *path.parent.parts):
        if len(os.fsencode(part)) > MAX_NAME_BYTES:
            raise UsageError(
                f"name too long ({len(os.fsencode(part))} bytes, at most {MAX_NAME_BYTES})",
                path,
                "use a shorter file name",
            )


def check_contained(path: str | os.PathLike[str], root: str | os.PathLike[str]) -> Path:
    """``path``, proven to lie under the folder ``root`` once both are resolved (symlinks and
    ``..`` followed): the last check before an output is written.

    Raises
    ------
    UsageError
        ``path`` resolves outside ``root``.
    """
    target = Path(path)
    try:
        resolved = target.resolve()
        top = Path(root).resolve()
    except (OSError, RuntimeError) as err:
        raise UsageError(f"cannot resolve the output path ({err})", target) from err
    if resolved != top and top not in resolved.parents:
        raise UsageError(
            f"output would be written outside the output folder {top}",
            target,
            "use names without path separators or '..'",
        )
    return target


def stale_temporaries(target: Path) -> list[Path]:
    """Temporary files an earlier, killed process left beside ``target``: names of
    :func:`atomic_paths`' and the output group's schemes for this very target, older than this
    process."""
    prefix = re.escape(f".{target.name}.")
    pattern = re.compile(
        f"{prefix}{_TMP_RANDOM}(\\.tmp{re.escape(target.suffix)}|\\.bak\\.tmp)", re.DOTALL
    )
    found = []
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return []
    for entry in entries:
        if not pattern.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if st.st_mtime < PROCESS_START and entry.is_file(follow_symlinks=False):
            found.append(Path(entry.path))
    return found


def remove_stale_temporaries(target: Path) -> None:
    """Remove :func:`stale_temporaries` of ``target`` (a SIGKILL's leftovers)."""
    for stale in stale_temporaries(target):
        with contextlib.suppress(OSError):
            stale.unlink()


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
        if os.path.lexists(target) and not overwrite:
            raise OutputExistsError("output exists", target, "pass --overwrite to replace it")
        check_name(target)
    tmps: list[Path] = []
    try:
        for target in targets:
            remove_stale_temporaries(target)
            try:
                fd, name = tempfile.mkstemp(
                    prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent
                )
            except OSError as err:
                raise OutputWriteError(_renamed(err), target) from err
            os.close(fd)
            tmps.append(Path(name))
        try:
            yield tmps
            mode = _file_mode()
            for tmp, target in zip(tmps, targets, strict=True):
                os.chmod(tmp, mode)
                _commit(tmp, target)
        except OSError as err:
            raise _output_error(err, tmps, targets) from err
    except BaseException:
        for tmp in tmps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise


def _output_error(err: OSError, tmps: list[Path], targets: list[Path]) -> OccfuseError | OSError:
    """An OS error while outputs were written, naming the file it happened to: the output for a
    write error (a full disk) or an error on a temporary, else the file the OS names."""
    names = {str(t): target for t, target in zip(tmps, targets, strict=True)}
    named = names.get(str(err.filename)) if err.filename is not None else None
    if named is None and err.filename is None and is_write_error(err):
        named = targets[0] if len(targets) == 1 else Path(os.path.commonpath(targets))
    if named is not None:
        return OutputWriteError(_renamed(err), named)
    if err.filename is not None:
        return os_error(err)
    if err.errno is None:  # raised by our own writing code ("cannot write ..."): the output's
        return OccfuseError(str(err), targets[0] if len(targets) == 1 else None)
    return err


def _renamed(err: OSError) -> OSError:
    """``err`` without its file name (a temporary's, which would mean nothing to the user)."""
    return OSError(err.errno, err.strerror)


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
