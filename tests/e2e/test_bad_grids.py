"""Bad grid files and grids that do not fit together: clear one-line errors from the CLI.

Every bad file goes through each command that reads a grid (``fuse`` as the first and as the
second grid, ``evaluate --grid``, ``evaluate --pattern``, ``plan``): the exit code is 1 (a bad
file) or 2 (a usage error), stderr is one line ``error: <the file>: ...`` without a traceback,
and no output is written.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.core.grid import Grid, GridSpec
from occfuse.errors import GridError, OccfuseError
from occfuse.io.grids import load_grid, save_grid

ROOT = Path(__file__).resolve().parents[2]


def occupancy() -> np.ndarray:
    """40 x 40 cells of 0.1 m: free, with a wall at column 25 open at the top."""
    occ = np.full((40, 40), 0.1, np.float32)
    occ[:30, 25] = 0.9
    return occ


def good_grid(
    origin: tuple[float, float] = (0.0, 0.0), resolution: float = 0.1, frame_id: str = "map"
) -> Grid:
    occ = occupancy()
    return Grid(occ, GridSpec(origin, resolution, occ.shape), frame_id, {"sensors": ["laser"]})


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A good grid (.npz and map.yaml + .pgm) and a path planned on it."""
    folder = tmp_path_factory.mktemp("good")
    save_grid(good_grid(), folder / "good.npz")
    save_grid(good_grid(), folder / "good.yaml")
    path = folder / "path.json"
    code, err = run(
        "plan", folder / "good.npz", "--start", "0.5,0.5", "--goal", "3.5,0.5", "-o", path
    )
    assert code == 0, err
    return {"npz": folder / "good.npz", "yaml": folder / "good.yaml", "path": path}


def run(*args: str | Path) -> tuple[int, str]:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    return result.exit_code, result.stderr


def assert_clear_error(code: int, err: str, names: Path, codes: tuple[int, ...] = (1, 2)) -> None:
    """Exit code 1 or 2 and one ``error:`` line that names the file."""
    assert code in codes, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err and "internal error" not in err, err
    assert str(names) in lines[0], f"{names.name} not named in: {err}"


# ---------------------------------------------------------------------------------------------
# The bad files.

Maker = Callable[[Path], Path]


def npz(**changes: Any) -> Maker:
    """An .npz with the standard keys, some replaced (None: the key left out)."""

    def make(folder: Path) -> Path:
        arrays: dict[str, Any] = {
            "occupancy": occupancy(),
            "resolution": np.array(0.1),
            "origin": np.array([0.0, 0.0]),
            "frame_id": np.array("map"),
            "meta": np.array("{}"),
        }
        arrays.update(changes)
        path = folder / "bad.npz"
        np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
        return path

    return make


def with_nan(value: float) -> np.ndarray:
    occ = occupancy()
    occ[3, 7] = value
    return occ


def raw(data: bytes | Callable[[bytes], bytes], name: str = "bad.npz") -> Maker:
    """A file of the given bytes, or of a function of a good .npz's bytes."""

    def make(folder: Path) -> Path:
        path = folder / name
        if callable(data):
            save_grid(good_grid(), folder / "model.npz")
            path.write_bytes(data((folder / "model.npz").read_bytes()))
            (folder / "model.npz").unlink()
        else:
            path.write_bytes(data)
        return path

    return make


def single_npy(folder: Path) -> Path:
    path = folder / "bad.npz"
    with path.open("wb") as f:
        np.save(f, occupancy())
    return path


def bad_npy_header(folder: Path) -> Path:
    path = folder / "bad.npz"
    header = b"\x93NUMPY\x01\x00\xff\xff{'descr': '<f4', 'fortran_order': False, 'shape': (9, 9), }"
    with zipfile.ZipFile(path, "w") as archive:
        for key in ("occupancy", "resolution", "origin", "frame_id", "meta"):
            archive.writestr(f"{key}.npy", header)
    return path


def object_array(folder: Path) -> Path:
    path = folder / "bad.npz"
    np.savez(
        path,
        occupancy=np.array([{"a": 1}], dtype=object),
        resolution=np.array(0.1),
        origin=np.array([0.0, 0.0]),
        frame_id=np.array("map"),
        meta=np.array("{}"),
    )
    return path


BAD_NPZ: dict[str, Maker] = {
    "NaN": npz(occupancy=with_nan(np.nan)),
    "inf": npz(occupancy=with_nan(np.inf)),
    "-inf": npz(occupancy=with_nan(-np.inf)),
    "above 1": npz(occupancy=with_nan(1.5)),
    "negative": npz(occupancy=with_nan(-0.1)),
    "float64": npz(occupancy=occupancy().astype(np.float64)),
    "uint8": npz(occupancy=(occupancy() * 255).astype(np.uint8)),
    "bool": npz(occupancy=occupancy() > 0.5),
    "object": object_array,
    "1-D": npz(occupancy=occupancy().ravel()),
    "3-D": npz(occupancy=occupancy()[None]),
    "3-D RGB-like": npz(occupancy=np.repeat(occupancy()[..., None], 3, axis=2)),
    "0-D": npz(occupancy=np.float32(0.5)),
    "no cells": npz(occupancy=np.zeros((0, 4), np.float32)),
    "no occupancy": npz(occupancy=None),
    "no resolution": npz(resolution=None),
    "no origin": npz(origin=None),
    "no frame_id": npz(frame_id=None),
    "no meta": npz(meta=None),
    "resolution NaN": npz(resolution=np.array(np.nan)),
    "resolution 0": npz(resolution=np.array(0.0)),
    "resolution negative": npz(resolution=np.array(-0.1)),
    "resolution text": npz(resolution=np.array("0.1")),
    "resolution a pair": npz(resolution=np.array([0.1, 0.1])),
    "origin of 3": npz(origin=np.array([0.0, 0.0, 0.0])),
    "origin inf": npz(origin=np.array([np.inf, 0.0])),
    "frame_id a number": npz(frame_id=np.array(3)),
    "meta not JSON": npz(meta=np.array("{not json")),
    "meta a list": npz(meta=np.array("[1]")),
    "meta with NaN": npz(meta=np.array('{"a": NaN}')),
    "a single .npy": single_npy,
    "garbage": raw(b"hello world" * 20),
    "empty": raw(b""),
    "truncated": raw(lambda b: b[: len(b) // 2]),
    "zip of bad arrays": bad_npy_header,
}


def map_yaml(
    image: str | None = "map.pgm", pixels: np.ndarray | bytes | None = None, **changes: Any
) -> Maker:
    """A map_server YAML with some keys changed, beside an image of ``pixels``."""

    def make(folder: Path) -> Path:
        doc = {
            "image": image,
            "mode": "trinary",
            "resolution": 0.1,
            "origin": [0.0, 0.0, 0.0],
            "negate": 0,
            "occupied_thresh": 0.65,
            "free_thresh": 0.196,
            **changes,
        }
        if pixels is None:
            save_grid(good_grid(), folder / "map.yaml")
        elif isinstance(pixels, bytes):
            (folder / str(image)).write_bytes(pixels)
        else:
            assert cv2.imwrite(str(folder / str(image)), pixels)
        path = folder / "bad.yaml"
        path.write_text(yaml.safe_dump({k: v for k, v in doc.items() if v is not None}))
        return path

    return make


def pgm_bytes() -> bytes:
    rows, cols = 40, 40
    return b"P5\n%d %d\n255\n" % (cols, rows) + bytes([254]) * (rows * cols)


def colour() -> np.ndarray:
    img = np.zeros((40, 40, 3), np.uint8)
    img[..., 1] = 200
    return img


def text(content: str, name: str = "bad.yaml") -> Maker:
    def make(folder: Path) -> Path:
        path = folder / name
        path.write_text(content)
        return path

    return make


def png_without_sidecar(folder: Path) -> Path:
    path = folder / "lonely.png"
    assert cv2.imwrite(str(path), np.full((40, 40), 254, np.uint8))
    return path


BAD_MAPS: dict[str, Maker] = {
    "image missing": map_yaml(image="nowhere.pgm"),
    "image not given": map_yaml(image=None),
    "image a list": map_yaml(image=["map.pgm"]),
    "image a folder": map_yaml(image="."),
    "colour image": map_yaml(image="colour.png", pixels=colour()),
    "colour with alpha": map_yaml(
        image="rgba.png", pixels=np.dstack([colour(), np.full((40, 40), 255, np.uint8)])
    ),
    "pgm truncated": map_yaml(image="cut.pgm", pixels=pgm_bytes()[:800]),
    "pgm header only": map_yaml(image="head.pgm", pixels=pgm_bytes()[:12]),
    "pgm empty": map_yaml(image="empty.pgm", pixels=b""),
    "pgm garbage": map_yaml(image="junk.pgm", pixels=b"P5\n-3 x\n255\n" + bytes(50)),
    "pgm of 10**12 pixels": map_yaml(
        image="huge.pgm",  # cv2.error, not None, from OpenCV
        pixels=b"P5\n1000000 1000000\n255\n" + bytes(50),
    ),
    "yaw": map_yaml(origin=[0.0, 0.0, 0.5]),
    "origin of 2": map_yaml(origin=[0.0, 0.0]),
    "origin text": map_yaml(origin="0 0 0"),
    "resolution text": map_yaml(resolution="fine"),
    "resolution NaN": map_yaml(resolution=float("nan")),
    "resolution 0": map_yaml(resolution=0.0),
    "no resolution": map_yaml(resolution=None),
    "mode unknown": map_yaml(mode="colour"),
    "thresholds crossed": map_yaml(occupied_thresh=0.1, free_thresh=0.9),
    "negate 2": map_yaml(negate=2),
    "occfuse block wrong": map_yaml(occfuse=[1, 2]),
    "YAML syntax": text("image: [\n"),
    "YAML a list": text("- 1\n- 2\n"),
    "YAML empty": text(""),
    "not UTF-8": raw(b"image: \xff\xfe\n", name="bad.yaml"),
    "png without sidecar": png_without_sidecar,
    "unknown suffix": text("x", name="grid.tif"),
    "missing file": lambda folder: folder / "nothing.npz",
}


def commands(bad: Path, good: dict[str, Path], out: Path) -> dict[str, list[str | Path]]:
    return {
        "fuse first": ["fuse", bad, good["npz"], "--method", "two-grid", "-o", out],
        "fuse second": ["fuse", good["npz"], bad, "--method", "two-grid", "-o", out],
        "evaluate --grid": ["evaluate", good["path"], "--pattern", good["npz"], "--grid", bad],
        "evaluate --pattern": ["evaluate", good["path"], "--pattern", bad],
        "plan": ["plan", bad, "--start", "0.5,0.5", "--goal", "3.5,0.5", "-o", out],
    }


@pytest.mark.parametrize("case", [*BAD_NPZ, *BAD_MAPS])
def test_a_bad_grid_file_is_a_one_line_error_naming_it(
    tmp_path: Path, good: dict[str, Path], case: str
) -> None:
    bad = {**BAD_NPZ, **BAD_MAPS}[case](tmp_path)
    before = set(tmp_path.iterdir())
    for name, args in commands(bad, good, tmp_path / "out.npz").items():
        code, err = run(*args)
        assert_clear_error(code, err, bad)
        assert set(tmp_path.iterdir()) == before, f"{name} left a file"


def test_the_good_grid_passes_the_same_commands(tmp_path: Path, good: dict[str, Path]) -> None:
    """The check above is not vacuous: a good grid passes every command."""
    for name, args in commands(good["yaml"], good, tmp_path / "out.npz").items():
        code, err = run(*args, *([] if name.startswith("evaluate") else ["--overwrite"]))
        assert code == 0, (name, err)


def test_the_commands_are_not_fooled_by_a_good_suffix(tmp_path: Path) -> None:
    """An .npz with a flipped byte in its zip directory or data: an error or the same grid."""
    save_grid(good_grid(), tmp_path / "model.npz")
    data = (tmp_path / "model.npz").read_bytes()
    want = load_grid(tmp_path / "model.npz")
    path = tmp_path / "flipped.npz"
    for offset in range(0, len(data), max(1, len(data) // 97)):
        flipped = bytearray(data)
        flipped[offset] ^= 0x5A
        path.write_bytes(bytes(flipped))
        code, err = run(
            "plan",
            path,
            "--start",
            "0.5,0.5",
            "--goal",
            "3.5,0.5",
            "-o",
            tmp_path / "p.json",
            "--overwrite",
        )
        if code == 0:  # a byte the format does not check (a date, padding): the same grid
            got = load_grid(path)
            assert np.array_equal(got.occupancy, want.occupancy) and got.spec == want.spec
        else:
            assert_clear_error(code, err, path, codes=(1, 2, 3))


def test_every_flipped_byte_of_an_npz(tmp_path: Path) -> None:
    """Found so: zlib.error and NotImplementedError escaped from the zip reader."""
    save_grid(good_grid(), tmp_path / "model.npz")
    data = (tmp_path / "model.npz").read_bytes()
    want = load_grid(tmp_path / "model.npz")
    path = tmp_path / "flipped.npz"
    for offset in range(len(data)):
        flipped = bytearray(data)
        flipped[offset] ^= 0xA5
        path.write_bytes(bytes(flipped))
        try:
            got = load_grid(path)
        except OccfuseError as err:
            assert str(path) in str(err) and "\n" not in str(err)
        else:
            assert np.array_equal(got.occupancy, want.occupancy) and got.spec == want.spec


def test_no_opencv_message_on_a_truncated_image(tmp_path: Path) -> None:
    """OpenCV logs its own line on stderr (from C, so only a real process shows it)."""
    bad = BAD_MAPS["pgm truncated"](tmp_path)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "occfuse.cli.main",
            "plan",
            str(bad),
            "--start",
            "0.5,0.5",
            "--goal",
            "3.5,0.5",
            "-o",
            str(tmp_path / "p.json"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert_clear_error(proc.returncode, proc.stderr, bad)


# ---------------------------------------------------------------------------------------------
# Grids that do not fit together.


@pytest.mark.parametrize(
    ("case", "grid", "message"),
    [
        ("other resolution", good_grid(resolution=0.05), "does not line up"),
        ("half a cell off", good_grid(origin=(0.05, 0.0)), "does not line up"),
        ("a third of a cell off", good_grid(origin=(0.0, 1.0 / 30)), "does not line up"),
        ("other frame", good_grid(frame_id="odom"), "frame 'odom' differs"),
        ("far apart", good_grid(origin=(1e7, 1e7)), "far"),
        ("a huge frame name", good_grid(frame_id="f" * 1_000_000), "differs from"),
    ],
    ids=[
        "other resolution",
        "half a cell off",
        "a third of a cell off",
        "other frame",
        "far apart",
        "huge frame name",
    ],
)
def test_fuse_of_mismatched_grids(
    tmp_path: Path, good: dict[str, Path], case: str, grid: Grid, message: str
) -> None:
    other = tmp_path / "other.npz"
    save_grid(grid, other)
    out = tmp_path / "fused.npz"
    for first, second in ((good["npz"], other), (good["yaml"], other)):
        code, err = run("fuse", first, second, "--method", "two-grid", "-o", out)
        assert_clear_error(code, err, other, codes=(1,))
        assert message in err and len(err) < 1000, err[:1000]  # (a name is cut, not echoed)
        assert not out.exists()


def test_fuse_of_aligned_grids_pads_with_unknown(tmp_path: Path, good: dict[str, Path]) -> None:
    """The counterpart: origins whole cells apart (and float noise) fuse to the union."""
    other = tmp_path / "other.npz"
    save_grid(good_grid(origin=(1.0 + 1e-12, -2.0)), other)
    out = tmp_path / "fused.npz"
    code, err = run("fuse", good["npz"], other, "--method", "two-grid", "-o", out)
    assert code == 0, err
    fused = load_grid(out)
    assert fused.spec.shape == (60, 50)
    assert np.isclose(fused.spec.origin_m[1], -2.0) and fused.spec.origin_m[0] == 0.0


def test_evaluate_resamples_a_grid_of_another_resolution(
    tmp_path: Path, good: dict[str, Path]
) -> None:
    """``evaluate --grid`` scores a grid on the pattern's cells (nearest cell), by design.

    The same map at half the cell size scores as the map itself.
    """
    fine = tmp_path / "fine.npz"
    occ = np.repeat(np.repeat(occupancy(), 2, axis=0), 2, axis=1)
    save_grid(Grid(occ, GridSpec((0.0, 0.0), 0.05, occ.shape), "map", {}), fine)
    quality = []
    for grid in (fine, good["npz"]):
        result = CliRunner().invoke(
            cli,
            [
                "evaluate",
                str(good["path"]),
                "--pattern",
                str(good["npz"]),
                "--grid",
                str(grid),
                "--json",
            ],
        )
        assert result.exit_code == 0, result.stderr
        quality.append(json.loads(result.stdout)["grid_quality"])
    assert quality[0] == quality[1]


INF_PATH = (
    '{"format": "occfuse.path/1", "found": true, '
    '"waypoints": {"world_m": [[0.5, 0.5], [Infinity, 0.5]], "cells": [[0, 0], [0, 1]]}}'
)


@pytest.mark.parametrize(
    "content",
    [
        "not json",
        "{}",
        '{"format": "occfuse-path"}',
        "[]",
        INF_PATH,
        INF_PATH.replace("Infinity", "NaN"),
    ],
)
def test_evaluate_with_a_bad_path_file(tmp_path: Path, good: dict[str, Path], content: str) -> None:
    bad = tmp_path / "path.json"
    bad.write_text(content)
    code, err = run("evaluate", bad, "--pattern", good["npz"])
    assert_clear_error(code, err, bad)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "the file is empty"),
        (b"hello world" * 20, "not an .npz archive (no zip signature)"),
        (b"\x89PNG\r\n\x1a\n" + bytes(40), "not an .npz archive (no zip signature)"),
    ],
)
def test_a_file_that_is_no_npz_says_so(tmp_path: Path, content: bytes, message: str) -> None:
    path = tmp_path / "grid.npz"
    path.write_bytes(content)
    with pytest.raises(GridError, match=re.escape(message)):
        load_grid(path)
