"""Atomic outputs: all or nothing, never over an existing file without overwrite."""

from __future__ import annotations

from pathlib import Path

import pytest

from occfuse.errors import OutputExistsError, UsageError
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
