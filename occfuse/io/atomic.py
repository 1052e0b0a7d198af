"""Atomic output files: written to a temporary name beside the target, renamed on success.

A command that fails or is interrupted leaves neither a partial file nor a stray temporary one.
"""

from __future__ import annotations

import contextlib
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
            raise UsageError(
                "output folder does not exist", path.parent, "create it first"
            )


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
            os.replace(tmp, target)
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
