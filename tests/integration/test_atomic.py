"""Atomic outputs: all or nothing, never over an existing file without overwrite."""

from __future__ import annotations

import errno
import io
import os
import stat
from pathlib import Path
from typing import Any

import pytest

from occfuse.errors import OutputExistsError, OutputWriteError, UsageError
from occfuse.io.atomic import atomic_paths, check_outputs, write_text_atomic


def test_failure_leaves_nothing(tmp_path: Path) -> None:
    a, b = tmp_path / "map.yaml", tmp_path / "map.pgm"
    with pytest.raises(RuntimeError), atomic_paths([a, b]) as (ta, tb):
        ta.write_text("x")
        tb.write_text("y")
        raise RuntimeError("fail half-way")
    assert list(tmp_path.iterdir()) == []


def test_success_writes_all_with_normal_permissions(tmp_path: Path) -> None:
    a, b = tmp_path / "map.yaml", tmp_path / "map.pgm"
    with atomic_paths([a, b]) as (ta, tb):
        assert ta.suffix == ".yaml" and tb.suffix == ".pgm"
        ta.write_text("x")
        tb.write_text("y")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.pgm", "map.yaml"]
    assert a.stat().st_mode & 0o044 == 0o044  # readable by others under the usual umask


def test_existing_output_needs_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "g.npz"
    out.write_text("old")
    with pytest.raises(OutputExistsError, match="--overwrite"):
        check_outputs([out], overwrite=False)
    with pytest.raises(OutputExistsError):
        write_text_atomic(out, "new", overwrite=False)
    assert out.read_text() == "old"
    write_text_atomic(out, "new", overwrite=True)
    assert out.read_text() == "new"


def test_check_outputs_rejects_duplicates_and_missing_folders(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="twice"):
        check_outputs([tmp_path / "a.png", tmp_path / "a.png"], overwrite=True)
    with pytest.raises(UsageError, match="folder does not exist"):
        check_outputs([tmp_path / "no" / "a.png"], overwrite=True)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_an_output_that_is_no_regular_file_is_refused_and_kept(tmp_path: Path) -> None:
    # a rename over a FIFO or a device node replaces the node itself (as root: /dev/null)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path in (fifo, Path(os.devnull)):
        for overwrite in (False, True):
            with pytest.raises(UsageError, match="not a regular file"):
                check_outputs([path], overwrite=overwrite)
    assert stat.S_ISFIFO(fifo.stat().st_mode) and stat.S_ISCHR(os.stat(os.devnull).st_mode)


def test_an_output_that_is_an_input_is_refused(tmp_path: Path) -> None:
    log = tmp_path / "in.mcap"
    log.write_bytes(b"data")
    (tmp_path / "sub").mkdir()
    via = tmp_path / "sub" / ".." / "in.mcap"  # the same file by another name
    (tmp_path / "link.mcap").symlink_to(log)
    for out in (log, via, tmp_path / "link.mcap"):
        with pytest.raises(UsageError, match="output is also an input"):
            check_outputs([out], overwrite=True, inputs=["-", None, log])
    check_outputs([tmp_path / "out.mcap"], overwrite=True, inputs=[log])
    assert log.read_bytes() == b"data"


class _FullDisk(io.RawIOBase):
    """A log's stream on a full disk: closing (flushing what is buffered) fails too."""

    def __init__(self, real: Any) -> None:
        self.real = real

    def close(self) -> None:
        self.real.close()
        raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("where", ["writing", "finishing"])
def test_a_log_writer_on_a_full_disk_names_the_log_and_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, where: str
) -> None:
    from occfuse.io import log_writer

    if where == "finishing":

        def finish(self: Any) -> None:
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(log_writer.Writer, "finish", finish)
    with pytest.raises(OutputWriteError) as err, log_writer.LogWriter(tmp_path / "x.mcap") as w:
        w._stream = _FullDisk(w._stream)
        if where == "writing":
            raise OSError(errno.ENOSPC, "No space left on device")
    assert Path(err.value.path or "") == tmp_path / "x.mcap"
    assert "No space left on device" in str(err.value) and list(tmp_path.iterdir()) == []
