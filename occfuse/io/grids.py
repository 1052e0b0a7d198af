"""Grid files: ``.npz`` (lossless), ``.png`` + YAML sidecar, and ROS map_server YAML + ``.pgm``.

The formats are those of docs/ARCHITECTURE.md, section "File formats":

``.npz``
    Keys ``occupancy`` (float32, rows × cols), ``resolution`` (float64 scalar), ``origin``
    (float64 (x, y)), ``frame_id`` (str) and ``meta`` (a JSON object as a string). Loaded with
    ``allow_pickle=False``. Written deterministically: the zip members carry a fixed date, so
    the same grid gives the same bytes.
``.png``
    8-bit gray with alpha (RGBA, the three colour channels equal), top image row = highest y,
    ``gray = rint(255 · (1 − P))`` (numpy's rint: half to even). Unknown cells (P exactly 0.5)
    keep their mid-grey but are fully transparent (alpha 0), every other cell is opaque.
    Written with a sidecar ``<stem>.yaml`` in map_server ``mode: scale`` form with
    ``free_thresh: 0.0`` and ``occupied_thresh: 1.0``. In scale mode map_server reads a pixel
    that is not opaque as unknown (-1): nav2 ``map_io`` tests ``alpha != opaque`` first, ROS 1
    ``map_server`` tests ``alpha < 1.0`` on the raw byte between the thresholds, which only
    alpha 0 passes. The opaque pixels follow the scale rule, which with those thresholds
    reduces to ``P = (255 − gray) / 255``: the PNG loads back within 1/255 (nav2 rounds it to
    whole percent, 0 free .. 100 occupied; ROS 1's ramp ``1 + 98 · ratio`` gives 1 .. 99).
    When ``--map-yaml`` names the PNG's sidecar itself, the PNG is written without one
    (:func:`save_png` with ``sidecar=False``).
``map.yaml`` + ``.pgm``
    map_server trinary: pixels exactly 0 (P > 0.65, occupied), 254 (P < 0.196, free) and 205
    (anything else, unknown); ``negate: 0``, ``occupied_thresh: 0.65``, ``free_thresh: 0.196``.
    map_server reads a pixel as ``p = (255 − pixel) / 255``: 0 → 1.0, 254 → 0.0039 and
    205 → 50/255 = 0.196078…, which is *just above* 0.196. So each value gives its class
    whether a loader compares strictly (``p > occ``, ``p < free``, nav2) or not
    (``p >= occ``, ``p <= free``, the ROS 1 documentation); 205 is safe only because
    0.196078 > 0.196 (``tests/test_grid_io.py`` checks both ways). The ``occfuse:`` key holds
    ``frame_id`` and ``meta``; map loaders ignore it.

Loading a map YAML follows nav2_map_server ``map_io.cpp`` (``loadMapYaml``,
``loadMapFromFile``). Keys ``image``, ``resolution``, ``origin`` (3 numbers), ``negate``,
``occupied_thresh`` and ``free_thresh`` are required and ``mode`` defaults to trinary; other keys
are ignored. With ``shade = pixel / max`` and ``occ = 1 − shade`` (``shade`` when negated):

- trinary: ``occ > occupied_thresh`` → 1.0, ``occ < free_thresh`` → 0.0, else 0.5; an alpha
  channel is averaged in with the gray, as map_server does;
- scale: as trinary outside the thresholds, in between ``P = (occ − free) / (occ_t − free)``
  (map_server's linear 0..100 ramp, kept as a float); a pixel that is not fully opaque is 0.5;
- raw: ``v = rint(shade · 255)``; ``P = v / 100`` for ``v <= 100``, else 0.5 (negate unused).

Departures from map_server, each an error instead of a silent guess: a yaw other than 0 (occfuse
grids are axis-aligned), a colour image (map_server averages the channels; an RGB image whose
channels are all equal is accepted as gray), free_thresh >= occupied_thresh.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import tokenize
import zipfile
import zlib
from collections.abc import Callable
from os import PathLike
from pathlib import Path
from typing import IO, Any, NamedTuple

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from occfuse.config import yaml_dump, yaml_load, yaml_problem
from occfuse.core.grid import UNKNOWN, Grid, GridSpec
from occfuse.errors import GridError, OutputWriteError, UsageError
from occfuse.imaging import imdecode_quiet
from occfuse.io.atomic import atomic_paths
from occfuse.io.hashing import file_sha256
from occfuse.io.stdio import STDIO, is_stdio, read_stdin

StrPath = str | PathLike[str]

OCCUPIED_THRESH = 0.65
"""map_server ``occupied_thresh`` written into trinary maps."""
FREE_THRESH = 0.196
"""map_server ``free_thresh`` written into trinary maps."""
PIXEL_OCCUPIED, PIXEL_FREE, PIXEL_UNKNOWN = 0, 254, 205
"""Trinary ``.pgm`` pixel values (see the module docstring for why they are safe)."""

NPZ_KEYS = ("occupancy", "resolution", "origin", "frame_id", "meta")
MODES = ("trinary", "scale", "raw")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
# What reading a damaged archive raises besides OSError and ValueError: zlib.error from a
# corrupt deflate stream, RuntimeError (NotImplementedError among them) from header bits that
# claim encryption or another method, SyntaxError or tokenize.TokenError from numpy parsing a
# damaged .npy header (which it reads before the zip CRC is checked).
_ZIP_ERRORS = (
    OSError,
    ValueError,
    EOFError,
    RuntimeError,
    SyntaxError,
    tokenize.TokenError,
    zipfile.BadZipFile,
    zlib.error,
)
_FORMATS_HINT = "use .npz, a map_server .yaml/.yml, or a .png/.pgm with its YAML sidecar"
_NPZ_HINT = "write it with occfuse or save_grid(); keys: " + ", ".join(NPZ_KEYS)
_YAML_HINT = "see the map_server map.yaml format: image, resolution, origin, negate, thresholds"


class MapParams(NamedTuple):
    """The parts of a map_server YAML occfuse uses."""

    image: Path
    mode: str
    resolution: float
    origin: tuple[float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float


# --- dispatch ----------------------------------------------------------------------------------


def load_grid(path: StrPath) -> Grid:
    """Load a grid, choosing the format by suffix (.npz, .yaml/.yml, .png/.pgm with sidecar).

    Raises
    ------
    GridError
        The file is missing, unreadable or invalid; the message names the file.
    UsageError
        The suffix is not a grid format.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".npz", ".yaml", ".yml", ".png", ".pgm"):
        raise UsageError(f"unknown grid format {suffix!r}", path, _FORMATS_HINT)
    if not path.is_file():
        raise GridError("grid file not found", path, "check the path")
    if suffix == ".npz":
        return load_npz(path)
    if suffix in (".yaml", ".yml"):
        return load_map_yaml(path)
    return _load_map(_sidecar(path), expect_image=path)


def save_grid(grid: Grid, path: StrPath, overwrite: bool = False) -> list[Path]:
    """Write ``grid`` atomically in the format of the suffix; return the files written.

    ``.npz`` writes one file; ``.png`` also writes ``<stem>.yaml``; ``.yaml``/``.yml`` also
    writes ``<stem>.pgm``. Files that belong together appear together or not at all.

    Raises
    ------
    OutputExistsError
        A file exists and ``overwrite`` is false.
    UsageError
        The suffix is not a writable grid format.
    GridError
        ``meta`` is not JSON-serialisable or the folder cannot be written.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return save_npz(grid, path, overwrite)
    if suffix == ".png":
        return save_png(grid, path, overwrite)
    if suffix in (".yaml", ".yml"):
        return save_map_yaml(grid, path, overwrite)
    raise UsageError(f"cannot write grid format {suffix!r}", path, "use .npz, .png or .yaml")


def _write_all(
    targets: list[Path], writers: list[Callable[[Path], None]], overwrite: bool
) -> list[Path]:
    """Run each writer on a temporary beside its target; rename all into place on success."""
    try:
        with atomic_paths(targets, overwrite) as tmps:
            for write, tmp in zip(writers, tmps, strict=True):
                write(tmp)
    except OutputWriteError as err:  # named, with its hint (a full disk: free some space)
        raise GridError(err.what, err.path, err.hint) from err
    except OSError as err:
        raise GridError(
            f"cannot write: {err.strerror or err}", targets[0], "check the folder is writable"
        ) from err
    return targets


def _meta_json(grid: Grid, path: Path) -> str:
    """``grid.meta`` as a canonical JSON string (sorted keys), or a :class:`GridError`."""
    try:
        return json.dumps(grid.meta, sort_keys=True, allow_nan=False, ensure_ascii=False)
    except (TypeError, ValueError) as err:
        raise GridError(
            f"grid meta is not JSON-serialisable ({err})",
            path,
            "keep meta to str, finite numbers, bools, None, lists and dicts",
        ) from err


# --- npz ---------------------------------------------------------------------------------------


def save_npz(
    grid: Grid,
    path: StrPath,
    overwrite: bool = False,
    extra_arrays: dict[str, NDArray[Any]] | None = None,
) -> list[Path]:
    """Write the lossless ``.npz``; byte-identical for equal grids (fixed zip dates).

    ``extra_arrays`` are stored beside the standard keys (``fuse --layers`` keeps its source
    grids so); :func:`load_grid` reads only the standard keys.
    """
    path = Path(path)
    arrays = _npz_arrays(grid, path, extra_arrays)
    return _write_all([path], [lambda tmp: _write_npz(tmp, arrays)], overwrite)


def _npz_arrays(
    grid: Grid, path: Path, extra_arrays: dict[str, NDArray[Any]] | None
) -> dict[str, NDArray[Any]]:
    """The members of a grid's ``.npz``: the standard keys, then ``extra_arrays``."""
    x, y = grid.spec.origin_m
    arrays: dict[str, NDArray[Any]] = {
        "occupancy": np.ascontiguousarray(grid.occupancy, dtype=np.float32),
        "resolution": np.array(grid.spec.resolution_m, dtype=np.float64),
        "origin": np.array([x, y], dtype=np.float64),
        "frame_id": np.array(grid.frame_id),
        "meta": np.array(_meta_json(grid, path)),
    }
    for key, value in (extra_arrays or {}).items():
        if key in arrays:
            raise UsageError(f"extra array {key!r} would replace a standard key", path)
        arrays[key] = np.asarray(value)
    return arrays


def npz_bytes(
    grid: Grid, extra_arrays: dict[str, NDArray[Any]] | None = None, name: StrPath = STDIO
) -> bytes:
    """The bytes :func:`save_npz` would write (for ``-o -``: standard output)."""
    buffer = io.BytesIO()
    _write_npz(buffer, _npz_arrays(grid, Path(name), extra_arrays))
    return buffer.getvalue()


_FAST_DEFLATE_BYTES = 4 << 20  # members this large are deflated at level 1, smaller at 6
"""Deflate level 6 (zlib's default, ``np.savez_compressed``'s) costs about 60 ns a byte on
noisy grids; level 1 is 3x faster for 5 % more bytes there (30 % on smooth grids, which are
small anyway). Grids of a million cells or more are written at level 1, smaller members (every
sample grid) at 6, so their bytes are unchanged; either way ``np.load`` reads them."""


def _write_npz(path: Path | io.BytesIO, arrays: dict[str, NDArray[Any]]) -> None:
    """Write ``arrays`` as a compressed npz whose members all carry the date 1980-01-01."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for key, array in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            # the level of a member opened by its ZipInfo (Python >= 3.13 aliases this name)
            info._compresslevel = 1 if array.nbytes >= _FAST_DEFLATE_BYTES else 6  # type: ignore[attr-defined]
            info.create_system = 3  # unix, whatever the host, for identical bytes everywhere
            info.external_attr = 0o644 << 16
            with archive.open(info, "w", force_zip64=True) as member:
                _write_npy(member, array)


_CHUNK_BYTES = 1 << 20  # a large member is handed to the compressor in pieces of this size


def _write_npy(member: IO[bytes], array: NDArray[Any]) -> None:
    """``np.lib.format.write_array`` without its 16 MB copy of a large array (same bytes).

    A large C-contiguous array gets the same version 1.0 header, then its buffer in 1 MB
    pieces (a zipfile member is not a real file, so ``write_array`` copies 16 MB pieces).
    """
    if array.nbytes < _FAST_DEFLATE_BYTES or not array.flags.c_contiguous or array.dtype.hasobject:
        np.lib.format.write_array(member, array, allow_pickle=False)
        return
    np.lib.format.write_array_header_1_0(member, np.lib.format.header_data_from_array_1_0(array))
    data = array.data.cast("B")
    for start in range(0, len(data), _CHUNK_BYTES):
        member.write(data[start : start + _CHUNK_BYTES])


def load_npz(path: StrPath) -> Grid:
    """Load and validate a grid ``.npz``.

    Raises
    ------
    GridError
        Unreadable file, a missing key, or a key of the wrong dtype, shape or values; the
        message names the file and the key.
    """
    path = Path(path)
    return _npz_grid(_read_npz(path), path)


def load_npz_bytes(data: bytes, name: StrPath = STDIO) -> Grid:
    """Load and validate a grid ``.npz`` held in memory (read from standard input); errors
    name ``name``."""
    path = Path(name)
    head = data[:6]
    if head[:4] != b"PK\x03\x04" and head != b"\x93NUMPY":
        what = "empty" if not head else "not an .npz archive (no zip signature)"
        raise GridError(
            what, path, "pipe a grid .npz in (occfuse build-grid ... -o - | occfuse ... -)"
        )
    return _npz_grid(_load_npz_arrays(io.BytesIO(data), path), path)


def load_grid_input(path: StrPath) -> tuple[Grid, str]:
    """A grid input and the SHA-256 of its bytes: a grid file, or ``-`` for an ``.npz`` on
    standard input (read whole)."""
    if is_stdio(path):
        data = read_stdin("a grid .npz")
        return load_npz_bytes(data), hashlib.sha256(data).hexdigest()
    return load_grid(path), file_sha256(path)


def _npz_grid(arrays: dict[str, NDArray[Any]], path: Path) -> Grid:
    """The grid of an archive's validated members."""
    occ = _npz_occupancy(arrays["occupancy"], path)
    resolution = _npz_number(arrays["resolution"], "resolution", (), path)
    origin = _npz_number(arrays["origin"], "origin", (2,), path)
    frame_id = _npz_text(arrays["frame_id"], "frame_id", path)
    meta = _npz_meta(arrays["meta"], path)
    try:
        spec = GridSpec((origin[0], origin[1]), float(resolution), occ.shape)
        return Grid(occ, spec, frame_id, meta)
    except GridError as err:
        raise GridError(err.what, path, err.hint or _NPZ_HINT) from err


def _reject(token: str) -> None:
    """``json`` hook refusing NaN and Infinity, which JSON does not have."""
    raise ValueError(f"{token} is not allowed")


def _npz_meta(arr: NDArray[Any], path: Path) -> dict[str, Any]:
    """The ``meta`` key parsed as a JSON object."""
    try:
        meta = json.loads(_npz_text(arr, "meta", path), parse_constant=_reject)
    except ValueError as err:
        raise GridError(f"key 'meta' is not valid JSON ({err})", path, _NPZ_HINT) from err
    except RecursionError as err:  # json decodes nested arrays and objects recursively
        raise GridError("key 'meta' is nested too deeply", path, _NPZ_HINT) from err
    if not isinstance(meta, dict):
        raise GridError("key 'meta' is not a JSON object", path, _NPZ_HINT)
    return meta


def _read_npz(path: Path) -> dict[str, NDArray[Any]]:
    """All :data:`NPZ_KEYS` of the archive, read without pickle."""
    try:
        with path.open("rb") as f:
            head = f.read(6)
    except OSError as err:
        raise GridError(f"cannot read ({err.strerror or err})", path, _NPZ_HINT) from err
    if head[:4] != b"PK\x03\x04" and head != b"\x93NUMPY":
        what = "the file is empty" if not head else "not an .npz archive (no zip signature)"
        raise GridError(what, path, _NPZ_HINT)
    return _load_npz_arrays(path, path)


def _load_npz_arrays(source: Path | io.BytesIO, path: Path) -> dict[str, NDArray[Any]]:
    """All :data:`NPZ_KEYS` of the archive ``source`` (a file or bytes), read without pickle."""
    try:
        data = np.load(source, allow_pickle=False)
    except _ZIP_ERRORS as err:
        raise GridError(f"not a readable .npz file ({err})", path, _NPZ_HINT) from err
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise GridError("a single .npy array, not an .npz archive", path, _NPZ_HINT)
    with data:
        missing = [key for key in NPZ_KEYS if key not in data.files]
        if missing:
            raise GridError(f"missing key(s) {', '.join(missing)}", path, _NPZ_HINT)
        return {key: _npz_member(data, key, path) for key in NPZ_KEYS}


MAX_NPZ_MEMBER_BYTES = 1 << 30
"""The largest array read from a grid ``.npz`` (1 GiB: a float32 grid of 16384 x 16384 cells,
820 m a side at 5 cm). The npy header's shape and dtype are checked before any data is read, so
a deflate bomb (MBs that inflate to GiB) is refused without inflating it."""


def _npz_member(data: np.lib.npyio.NpzFile, key: str, path: Path) -> NDArray[Any]:
    """One array of the archive; an object array (which needs pickle) is an error, and so is
    one whose header claims more than :data:`MAX_NPZ_MEMBER_BYTES`."""
    try:
        assert data.zip is not None  # (an open NpzFile)
        with data.zip.open(f"{key}.npy") as member:
            version = np.lib.format.read_magic(member)
            if version == (1, 0):
                shape, _fortran, dtype = np.lib.format.read_array_header_1_0(member)
            else:
                shape, _fortran, dtype = np.lib.format.read_array_header_2_0(member)
        nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if nbytes > MAX_NPZ_MEMBER_BYTES:
            raise GridError(
                f"key {key!r} claims {nbytes} bytes (shape {shape}), more than occfuse reads "
                f"({MAX_NPZ_MEMBER_BYTES >> 20} MiB)",
                path,
                "a damaged or hostile file; save the grid again",
            )
        return data[key]
    except _ZIP_ERRORS as err:
        raise GridError(f"key {key!r} is unreadable ({err})", path, _NPZ_HINT) from err


def _npz_occupancy(arr: NDArray[Any], path: Path) -> NDArray[np.float32]:
    """The ``occupancy`` key, checked: float32, 2-D, finite probabilities."""
    if arr.dtype != np.float32:
        raise GridError(
            f"key 'occupancy' has dtype {arr.dtype}, expected float32",
            path,
            "convert with occupancy.astype(numpy.float32)",
        )
    if arr.ndim != 2 or arr.size == 0:
        raise GridError(f"key 'occupancy' has shape {arr.shape}, expected (rows, cols)", path)
    bad = ~np.isfinite(arr) | (arr < 0.0) | (arr > 1.0)
    if bad.any():
        first = [int(i) for i in np.argwhere(bad)[0]]
        raise GridError(
            f"key 'occupancy' holds NaN, inf or values outside [0, 1] in {int(bad.sum())} "
            f"cell(s), first at {first}",
            path,
            "occupancy must be probabilities in [0, 1]",
        )
    return arr


def _npz_number(arr: NDArray[Any], key: str, shape: tuple[int, ...], path: Path) -> NDArray[Any]:
    """A real-valued key of the given shape (ints are accepted), as float64."""
    if arr.dtype.kind not in "fiu" or arr.shape != shape:
        raise GridError(
            f"key {key!r} is {arr.dtype} of shape {arr.shape}, expected float64 of shape {shape}",
            path,
            _NPZ_HINT,
        )
    if not np.all(np.isfinite(arr)):
        raise GridError(f"key {key!r} is not finite: {arr.tolist()}", path, _NPZ_HINT)
    return arr.astype(np.float64)


def _npz_text(arr: NDArray[Any], key: str, path: Path) -> str:
    """A scalar string key."""
    if arr.dtype.kind != "U" or arr.shape != ():
        raise GridError(f"key {key!r} is {arr.dtype} of shape {arr.shape}, expected a str", path)
    return str(arr)


# --- images and YAML pairs ---------------------------------------------------------------------


def trinary_pixels(occupancy: NDArray[np.floating[Any]]) -> NDArray[np.uint8]:
    """map_server trinary pixels: 0 where P > 0.65, 254 where P < 0.196, else 205 (no flip).

    P is compared in float64 as stored, so float32 0.65 (0.6499999762) is unknown and float32
    0.196 (0.1959999949) is free.
    """
    p = np.asarray(occupancy, dtype=np.float64)
    out = np.full(p.shape, PIXEL_UNKNOWN, dtype=np.uint8)
    out[p > OCCUPIED_THRESH] = PIXEL_OCCUPIED
    out[p < FREE_THRESH] = PIXEL_FREE
    return out


def scale_pixels(occupancy: NDArray[np.floating[Any]]) -> NDArray[np.uint8]:
    """Gray pixels ``rint(255 · (1 − P))`` (black occupied, white free; no flip)."""
    p = np.asarray(occupancy, dtype=np.float64)
    return np.rint(255.0 * (1.0 - p)).astype(np.uint8)


def png_pixels(occupancy: NDArray[np.floating[Any]]) -> NDArray[np.uint8]:
    """BGRA pixels of the grid PNG (no flip): :func:`scale_pixels` in the three colour
    channels, alpha 0 on unknown cells (P exactly 0.5) and 255 elsewhere."""
    gray = scale_pixels(occupancy)
    alpha = np.where(np.asarray(occupancy) == UNKNOWN, 0, 255).astype(np.uint8)
    return np.dstack([gray, gray, gray, alpha])


def save_png(
    grid: Grid, path: StrPath, overwrite: bool = False, sidecar: bool = True
) -> list[Path]:
    """Write ``<stem>.png`` (gray, unknown transparent) and its sidecar ``<stem>.yaml``
    (map_server scale mode); without ``sidecar`` the PNG alone (its YAML is written by
    another output, e.g. a map.yaml of the same name)."""
    path = Path(path)
    if not sidecar:
        image = _encode_image(np.flipud(png_pixels(grid.occupancy)), path)

        def write(tmp: Path) -> None:
            tmp.write_bytes(image)

        return _write_all([path], [write], overwrite)
    return _save_pair(grid, path.with_suffix(".yaml"), path, "scale", overwrite)


def save_map_yaml(grid: Grid, path: StrPath, overwrite: bool = False) -> list[Path]:
    """Write a map_server ``<stem>.yaml`` and its trinary ``<stem>.pgm`` beside it."""
    path = Path(path)
    return _save_pair(grid, path, path.with_suffix(".pgm"), "trinary", overwrite)


def _save_pair(
    grid: Grid, yaml_path: Path, image_path: Path, mode: str, overwrite: bool
) -> list[Path]:
    """Write an image and its map_server YAML together (trinary .pgm or scale .png)."""
    if mode == "trinary":
        pixels, thresholds = trinary_pixels(grid.occupancy), (OCCUPIED_THRESH, FREE_THRESH)
    else:
        pixels, thresholds = png_pixels(grid.occupancy), (1.0, 0.0)
    image = _encode_image(np.flipud(pixels), image_path)
    text = _map_yaml_text(grid, image_path.name, mode, thresholds, yaml_path)
    writers = [lambda tmp: tmp.write_bytes(image), lambda tmp: tmp.write_text(text, "utf-8")]
    return _write_all([image_path, yaml_path], writers, overwrite)


def _encode_image(pixels: NDArray[np.uint8], path: Path) -> bytes:
    """Bytes of an 8-bit image: binary P5 for .pgm (gray), PNG otherwise (gray or BGRA)."""
    if path.suffix.lower() == ".pgm":
        rows, cols = pixels.shape
        return b"P5\n%d %d\n255\n" % (cols, rows) + np.ascontiguousarray(pixels).tobytes()
    ok, buffer = cv2.imencode(".png", pixels)
    if not ok:  # pragma: no cover - OpenCV does not fail on a valid uint8 image
        raise GridError("PNG encoding failed", path)
    return buffer.tobytes()


def _map_yaml_text(
    grid: Grid, image_name: str, mode: str, thresholds: tuple[float, float], path: Path
) -> str:
    """The map_server YAML of ``grid`` with its ``occfuse:`` provenance block."""
    x, y = grid.spec.origin_m
    doc = {
        "image": image_name,
        "mode": mode,
        "resolution": grid.spec.resolution_m,
        "origin": [x, y, 0.0],
        "negate": 0,
        "occupied_thresh": thresholds[0],
        "free_thresh": thresholds[1],
        "occfuse": {"frame_id": grid.frame_id, "meta": json.loads(_meta_json(grid, path))},
    }
    # ASCII only (non-ASCII escaped): a raw U+0085 or U+2028 in meta would be read as a newline
    return yaml_dump(doc, default_flow_style=None)


def load_map_yaml(path: StrPath) -> Grid:
    """Load a map_server YAML and its image as a grid (rules in the module docstring).

    Raises
    ------
    GridError
        Unreadable YAML, a missing or invalid key, yaw != 0, a missing, undecodable or colour
        image; the message names the YAML (and the image).
    """
    return _load_map(Path(path), expect_image=None)


def _load_map(path: Path, expect_image: Path | None) -> Grid:
    """Load a map YAML; with ``expect_image``, check that the YAML names that image."""
    doc = _read_yaml(path)
    params = _map_params(doc, path)
    if expect_image is not None and params.image.resolve() != expect_image.resolve():
        raise GridError(
            f"sidecar {path.name} describes image {params.image.name}, not {expect_image.name}",
            expect_image,
            f"load {path.name} itself",
        )
    occ = np.flipud(_map_occupancy(_read_gray(params.image, path), params))
    frame_id, meta = _provenance(doc, path)
    try:
        return Grid(occ, GridSpec(params.origin, params.resolution, occ.shape), frame_id, meta)
    except GridError as err:
        raise GridError(err.what, path, err.hint or _YAML_HINT) from err


def _sidecar(image: Path) -> Path:
    """The YAML beside ``image`` with the same stem (.yaml, then .yml)."""
    for suffix in (".yaml", ".yml"):
        candidate = image.with_suffix(suffix)
        if candidate.is_file():
            return candidate
    raise GridError(
        "image has no YAML sidecar, so its resolution and origin are unknown",
        image,
        f"give the map YAML instead, or write {image.stem}.yaml beside it ({_YAML_HINT})",
    )


def _read_yaml(path: Path) -> dict[str, Any]:
    """The YAML document at ``path``, which must be a mapping (``yaml.safe_load``)."""
    try:
        doc = yaml_load(path.read_text(encoding="utf-8"))
    except RecursionError as err:  # PyYAML composes nested collections recursively
        raise GridError("unreadable YAML (nested too deeply)", path, _YAML_HINT) from err
    except yaml.YAMLError as err:
        raise GridError(f"unreadable YAML ({yaml_problem(err)})", path, _YAML_HINT) from err
    except (OSError, UnicodeDecodeError) as err:
        raise GridError(f"unreadable YAML ({err})", path, _YAML_HINT) from err
    if not isinstance(doc, dict):
        raise GridError("not a map YAML (expected a mapping of keys)", path, _YAML_HINT)
    return doc


def _number(doc: dict[str, Any], key: str, path: Path) -> float:
    """``doc[key]`` as a finite float (numbers written as ``5e-2`` load as str in PyYAML)."""
    if key not in doc:
        raise GridError(f"missing key {key!r}", path, _YAML_HINT)
    value = doc[key]
    try:
        if isinstance(value, bool):
            raise ValueError
        number = float(value)
    except (TypeError, ValueError) as err:
        raise GridError(f"key {key!r} is not a number: {value!r}", path, _YAML_HINT) from err
    if not math.isfinite(number):
        raise GridError(f"key {key!r} is not finite: {value!r}", path, _YAML_HINT)
    return number


def _map_params(doc: dict[str, Any], path: Path) -> MapParams:
    """The validated keys of a map YAML; the image path resolved against the YAML's folder."""
    image = doc.get("image")
    if not isinstance(image, str) or not image:
        raise GridError("key 'image' is missing or empty", path, _YAML_HINT)
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise GridError(f"key 'mode' is {mode!r}", path, f"use one of {', '.join(MODES)}")
    occupied, free = _number(doc, "occupied_thresh", path), _number(doc, "free_thresh", path)
    if not 0.0 <= free < occupied <= 1.0:
        raise GridError(
            f"thresholds free {free}, occupied {occupied}",
            path,
            "need 0 <= free_thresh < occupied_thresh <= 1",
        )
    return MapParams(
        image=path.parent / image,  # an absolute image path replaces the folder
        mode=mode,
        resolution=_number(doc, "resolution", path),
        origin=_origin(doc, path),
        negate=_negate(doc, path),
        occupied_thresh=occupied,
        free_thresh=free,
    )


def _origin(doc: dict[str, Any], path: Path) -> tuple[float, float]:
    """(x, y) of ``origin: [x, y, yaw]``; a yaw other than 0 is an error."""
    origin = doc.get("origin")
    if not isinstance(origin, list) or len(origin) != 3:
        raise GridError(f"key 'origin' is {origin!r}", path, "write origin: [x, y, yaw]")
    x, y, yaw = (_number({"origin": v}, "origin", path) for v in origin)
    if yaw != 0.0:
        raise GridError(
            f"origin yaw is {yaw} rad; occfuse grids are axis-aligned",
            path,
            "rotate the image so that yaw is 0 and set origin: [x, y, 0.0]",
        )
    return x, y


def _negate(doc: dict[str, Any], path: Path) -> bool:
    """``negate`` as 0/1 or false/true, as nav2 reads it."""
    value = doc.get("negate")
    if value not in (0, 1):  # True and False compare equal to 1 and 0
        raise GridError(f"key 'negate' is {value!r}", path, "write negate: 0 (or 1)")
    return bool(value)


class _Pixels(NamedTuple):
    """Gray levels (top row first), the alpha channel or None, and the level of white."""

    gray: NDArray[np.float64]
    alpha: NDArray[np.float64] | None
    full: float


def _read_gray(image: Path, yaml_path: Path) -> _Pixels:
    """The pixels of a gray image (an RGB(A) image with equal channels counts as gray)."""
    if not image.is_file():
        raise GridError(
            f"image {image} not found",
            yaml_path,
            "fix 'image:' (a relative path is relative to the YAML file)",
        )
    data = np.frombuffer(image.read_bytes(), dtype=np.uint8)
    img = imdecode_quiet(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None or img.dtype not in (np.uint8, np.uint16) or img.ndim not in (2, 3):
        raise GridError(f"cannot decode image {image.name}", yaml_path, "use an 8-bit .pgm or .png")
    full = 255.0 if img.dtype == np.uint8 else 65535.0
    if img.ndim == 2:
        return _Pixels(img.astype(np.float64), None, full)
    colour = img[..., :3]
    if img.shape[2] < 3 or np.any(colour != colour[..., :1]):
        raise GridError(
            f"image {image.name} is in colour", yaml_path, "convert it to 8-bit grayscale"
        )
    alpha = img[..., 3].astype(np.float64) if img.shape[2] == 4 else None
    return _Pixels(img[..., 0].astype(np.float64), alpha, full)


def _map_occupancy(pixels: _Pixels, params: MapParams) -> NDArray[np.float32]:
    """Occupancy probability of each pixel by the map_server rule of ``params.mode``.

    ``occ`` is computed as ``(full - level) / full`` rather than ``1 - level / full`` so that
    it is exactly the documented ``(255 - pixel) / 255``.
    """
    gray, alpha, full = pixels
    if params.mode == "raw":
        value = np.rint(gray / full * 255.0)
        return np.where(value <= 100.0, value / 100.0, UNKNOWN).astype(np.float32)
    level, top = gray, full
    if params.mode == "trinary" and alpha is not None:
        level, top = 3.0 * gray + alpha, 4.0 * full  # map_server averages alpha with r, g, b
    occ = level / top if params.negate else (top - level) / top
    occ_t, free_t = params.occupied_thresh, params.free_thresh
    between = UNKNOWN if params.mode == "trinary" else (occ - free_t) / (occ_t - free_t)
    p = np.where(occ > occ_t, 1.0, np.where(occ < free_t, 0.0, between))
    if params.mode == "scale" and alpha is not None:
        p = np.where(alpha < full, UNKNOWN, p)  # not fully opaque: unknown
    return p.astype(np.float32)


def _provenance(doc: dict[str, Any], path: Path) -> tuple[str, dict[str, Any]]:
    """``frame_id`` and ``meta`` from the ``occfuse:`` block, or ``"map"`` and ``{}``."""
    block = doc.get("occfuse", {})
    if isinstance(block, dict):
        frame_id, meta = block.get("frame_id", "map"), block.get("meta", {})
        if isinstance(frame_id, str) and isinstance(meta, dict):
            return frame_id, meta
    raise GridError("key 'occfuse' must hold frame_id (str) and meta (mapping)", path)


# --- ROS messages ------------------------------------------------------------------------------


def grid_to_occupancy_msg_values(grid: Grid) -> NDArray[np.int8]:
    """``nav_msgs/msg/OccupancyGrid.data`` for ``grid``: int8, flat, row-major, row 0 first.

    A cell is ``rint(100 · P)`` (0 free … 100 occupied, half to even), except that a cell with
    P exactly 0.5 (unknown) is -1. OccupancyGrid's row 0 is at its origin, as ours is, so
    there is no flip; ``info.width`` is ``spec.shape[1]``, ``info.height`` ``spec.shape[0]``.
    """
    p = grid.occupancy
    values = np.rint(p.astype(np.float64) * 100.0).astype(np.int8)
    values[p == UNKNOWN] = -1
    return values.ravel()
