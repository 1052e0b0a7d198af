"""Tests of occfuse.io.grids: round trips of every grid format and the errors of bad files."""

from __future__ import annotations

import contextlib
import json
import math
import tempfile
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from occfuse.core.grid import Grid, GridSpec
from occfuse.errors import GridError, OutputExistsError, UsageError
from occfuse.io import grids as gio
from occfuse.io.grids import (
    FREE_THRESH,
    OCCUPIED_THRESH,
    grid_to_occupancy_msg_values,
    load_grid,
    save_grid,
)

_F32 = np.float32
SPECIAL = [  # float32 values at and around the thresholds
    float(v)
    for v in [0.0, 1.0, 0.5, _F32(0.65), _F32(0.196), _F32(50 / 255)]
    + [np.nextafter(_F32(t), _F32(d)) for t in (0.65, 0.196) for d in (0, 1)]
]
probabilities = st.one_of(st.floats(0, 1, width=32), st.sampled_from(SPECIAL))
origins = st.tuples(st.floats(-100, 100), st.floats(-100, 100))
specs = st.builds(
    GridSpec, origins, st.floats(0.01, 1.0), st.tuples(st.integers(1, 64), st.integers(1, 64))
)
io_settings = settings(max_examples=40, deadline=None)


@st.composite
def grids(draw: st.DrawFn) -> Grid:
    spec = draw(specs)
    occ = draw(hnp.arrays(np.float32, spec.shape, elements=probabilities))
    frame = draw(st.sampled_from(["map", "odom", "wörld"]))
    meta = draw(st.dictionaries(st.text(max_size=5), st.integers() | st.text(max_size=5)))
    return Grid(occ, spec, frame, meta)


@contextlib.contextmanager
def scratch() -> Iterator[Path]:
    """A fresh folder per hypothesis example (tmp_path is shared by all examples)."""
    with tempfile.TemporaryDirectory() as name:
        yield Path(name)


def classes(p: np.ndarray, occupied: float = OCCUPIED_THRESH, free: float = FREE_THRESH) -> Any:
    """1 occupied, 0 free, -1 unknown by the writer's (strict) rule."""
    p = np.asarray(p, np.float64)
    return np.where(p > occupied, 1, np.where(p < free, 0, -1))


def read_pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    magic, cols, rows, depth, body = data.split(maxsplit=4)
    assert (magic, depth) == (b"P5", b"255")
    return np.frombuffer(body, np.uint8).reshape(int(rows), int(cols))


def write_map(folder: Path, image: np.ndarray, name: str = "hand", **keys: Any) -> Path:
    """A hand-made map_server pair: ``image`` written top row first, plus its YAML."""
    suffix = keys.pop("suffix", ".pgm")
    image_path = folder / f"{name}{suffix}"
    assert cv2.imwrite(str(image_path), image)
    doc = {
        "image": image_path.name,
        "resolution": 0.5,
        "origin": [1.0, 2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "image_key": None,
    } | keys
    doc["image"] = doc.pop("image_key") or doc["image"]
    doc = {k: v for k, v in doc.items() if v is not None}
    yaml_path = folder / f"{name}.yaml"
    yaml_path.write_text(yaml.safe_dump(doc))
    return yaml_path


# --- round trips ------------------------------------------------------------------------------


@io_settings
@given(grids())
def test_npz_round_trip_is_exact(grid: Grid) -> None:
    with scratch() as folder:
        assert save_grid(grid, folder / "g.npz") == [folder / "g.npz"]
        back = load_grid(folder / "g.npz")
    assert back.spec == grid.spec
    assert back.occupancy.dtype == np.float32
    np.testing.assert_array_equal(back.occupancy, grid.occupancy)
    assert (back.frame_id, back.meta) == (grid.frame_id, grid.meta)


def test_npz_layout(tmp_path: Path) -> None:
    grid = Grid(np.zeros((2, 3)), GridSpec((1.0, -2.0), 0.25, (2, 3)), meta={"v": "0.1"})
    save_grid(grid, tmp_path / "g.npz")
    with np.load(tmp_path / "g.npz", allow_pickle=False) as data:
        assert sorted(data.files) == sorted(gio.NPZ_KEYS)
        assert data["occupancy"].dtype == np.float32 and data["occupancy"].shape == (2, 3)
        assert data["resolution"].dtype == np.float64 and data["resolution"].shape == ()
        assert data["origin"].dtype == np.float64 and data["origin"].tolist() == [1.0, -2.0]
        assert str(data["frame_id"]) == "map"
        assert json.loads(str(data["meta"])) == {"v": "0.1"}


def test_npz_bytes_are_deterministic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    grid = Grid(np.random.default_rng(0).random((20, 30)), GridSpec((0, 0), 0.1, (20, 30)))
    save_grid(grid, tmp_path / "a.npz")
    later = time.time() + 3 * 86400.0  # zip dates have 2 s resolution: move the clock by days
    monkeypatch.setattr(time, "time", lambda: later)
    same = Grid(grid.occupancy.copy(), grid.spec, meta={})
    save_grid(same, tmp_path / "b.npz")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()


@io_settings
@given(grids())
def test_png_round_trip_within_quantisation(grid: Grid) -> None:
    with scratch() as folder:
        written = save_grid(grid, folder / "g.png")
        assert sorted(p.name for p in written) == ["g.png", "g.yaml"]
        image = cv2.imread(str(folder / "g.png"), cv2.IMREAD_UNCHANGED)
        assert image is not None
        back = load_grid(folder / "g.png")
        again = load_grid(folder / "g.yaml")
    gray = np.rint(255.0 * (1.0 - grid.occupancy.astype(np.float64)))
    unknown = grid.occupancy == 0.5
    assert image.dtype == np.uint8 and image.shape == (*grid.spec.shape, 4)
    for channel in range(3):  # top image row = highest y
        np.testing.assert_array_equal(image[..., channel], np.flipud(gray))
    np.testing.assert_array_equal(image[..., 3], np.flipud(np.where(unknown, 0, 255)))
    expected = np.where(unknown, 0.5, (255.0 - gray) / 255.0).astype(np.float32)
    np.testing.assert_array_equal(back.occupancy, expected)
    np.testing.assert_array_equal(again.occupancy, expected)
    assert np.abs(back.occupancy - grid.occupancy).max() <= 0.5 / 255 + 1e-6
    assert back.spec == grid.spec
    assert (back.frame_id, back.meta) == (grid.frame_id, grid.meta)


@io_settings
@given(grids())
def test_map_yaml_round_trip_keeps_classes(grid: Grid) -> None:
    with scratch() as folder:
        written = save_grid(grid, folder / "map.yaml")
        assert sorted(p.name for p in written) == ["map.pgm", "map.yaml"]
        pixels = read_pgm(folder / "map.pgm")
        doc = yaml.safe_load((folder / "map.yaml").read_text())
        back = load_grid(folder / "map.yaml")
        from_pgm = load_grid(folder / "map.pgm")
    assert set(np.unique(pixels)) <= {0, 205, 254}
    expected_pixels = np.choose(classes(grid.occupancy) + 1, [205, 254, 0])
    np.testing.assert_array_equal(pixels, np.flipud(expected_pixels))
    np.testing.assert_array_equal(classes(back.occupancy), classes(grid.occupancy))
    assert set(np.unique(back.occupancy)) <= {0.0, 0.5, 1.0}
    np.testing.assert_array_equal(from_pgm.occupancy, back.occupancy)
    assert back.spec == grid.spec and (back.frame_id, back.meta) == (grid.frame_id, grid.meta)
    x, y = grid.spec.origin_m
    assert doc["origin"] == [x, y, 0.0] and doc["image"] == "map.pgm"
    assert (doc["mode"], doc["negate"]) == ("trinary", 0)
    assert (doc["occupied_thresh"], doc["free_thresh"]) == (0.65, 0.196)
    assert doc["occfuse"] == {"frame_id": grid.frame_id, "meta": grid.meta}


def test_trinary_pixels_survive_strict_and_non_strict_loaders(tmp_path: Path) -> None:
    occ = np.array([[1.0, 0.0, 0.5, 0.65, 0.196, 0.3]], np.float32)
    save_grid(Grid(occ, GridSpec((0, 0), 1.0, occ.shape)), tmp_path / "map.yaml")
    pixels = read_pgm(tmp_path / "map.pgm").astype(np.float64)
    p = (255.0 - pixels) / 255.0  # map_server, negate 0
    strict = np.where(p > 0.65, 1, np.where(p < 0.196, 0, -1))
    loose = np.where(p >= 0.65, 1, np.where(p <= 0.196, 0, -1))
    np.testing.assert_array_equal(strict, classes(occ))
    np.testing.assert_array_equal(loose, classes(occ))
    # why 205 works: 50/255 is just above free_thresh, in float64 and in float32
    assert (255 - 205) / 255 > 0.196 and np.float32(50 / 255) > np.float32(0.196)
    assert (255 - 254) / 255 < 0.196 and (255 - 0) / 255 > 0.65


def test_sidecar_is_map_server_scale_form(tmp_path: Path) -> None:
    grid = Grid(np.zeros((2, 2)), GridSpec((-3.5, 4.25), 0.05, (2, 2)))
    save_grid(grid, tmp_path / "view.png")
    doc = yaml.safe_load((tmp_path / "view.yaml").read_text())
    assert doc["image"] == "view.png" and doc["mode"] == "scale"
    assert doc["origin"] == [-3.5, 4.25, 0.0] and doc["resolution"] == 0.05
    assert doc["negate"] == 0 and {"occupied_thresh", "free_thresh"} <= set(doc)


def test_msg_values() -> None:
    occ = np.array([[0.0, 0.5, 1.0], [0.004, 0.4999, 0.656]], np.float32)
    values = grid_to_occupancy_msg_values(Grid(occ, GridSpec((0, 0), 1.0, (2, 3))))
    assert values.dtype == np.int8 and values.shape == (6,)
    assert values.tolist() == [0, -1, 100, 0, 50, 66]  # row 0 (the origin row) first


# --- loading hand-made maps -------------------------------------------------------------------


def test_load_trinary_thresholds_and_flip(tmp_path: Path) -> None:
    image = np.array([[0, 254, 205], [100, 200, 255]], np.uint8)  # top row = highest y
    grid = load_grid(write_map(tmp_path, image))
    # occ = (255 - pixel) / 255: 1.0, 0.004, 0.196 | 0.608, 0.216, 0.0
    np.testing.assert_array_equal(grid.occupancy, [[0.5, 0.5, 0.0], [1.0, 0.0, 0.5]])
    assert grid.spec == GridSpec((1.0, 2.0), 0.5, (2, 3)) and grid.meta == {}


def test_load_scale_and_negate(tmp_path: Path) -> None:
    image = np.array([[0, 40, 128, 255]], np.uint8)
    grid = load_grid(write_map(tmp_path, image, mode="scale"))
    occ = (255.0 - image[0]) / 255.0
    ramp = (occ[2] - 0.196) / (0.65 - 0.196)
    np.testing.assert_allclose(grid.occupancy[0], [1.0, 1.0, ramp, 0.0], rtol=1e-6)
    negated = load_grid(write_map(tmp_path, image, name="neg", mode="scale", negate=1))
    np.testing.assert_allclose(negated.occupancy[0], [0.0, 0.0, (128 / 255 - 0.196) / 0.454, 1])


def test_load_scale_alpha_is_unknown(tmp_path: Path) -> None:
    gray = np.array([[0, 255]], np.uint8)
    image = np.dstack([gray, gray, gray, np.array([[255, 10]], np.uint8)])
    grid = load_grid(write_map(tmp_path, image, mode="scale", suffix=".png"))
    np.testing.assert_array_equal(grid.occupancy, [[1.0, 0.5]])


def test_load_raw(tmp_path: Path) -> None:
    image = np.array([[0, 37, 100, 101, 255]], np.uint8)
    grid = load_grid(write_map(tmp_path, image, mode="raw"))
    np.testing.assert_allclose(grid.occupancy[0], [0.0, 0.37, 1.0, 0.5, 0.5], rtol=1e-6)


def test_load_png_image_rgb_gray_and_absolute_path(tmp_path: Path) -> None:
    gray = np.array([[0, 254]], np.uint8)
    (tmp_path / "img").mkdir()
    image_path = tmp_path / "img" / "rgb.png"
    cv2.imwrite(str(image_path), np.dstack([gray] * 3))
    doc = {"image": str(image_path), "resolution": 0.1, "origin": [0, 0, 0], "negate": 0}
    doc |= {"occupied_thresh": 0.65, "free_thresh": 0.196, "somebody_elses_key": [1]}
    (tmp_path / "abs.yml").write_text(yaml.safe_dump(doc))
    np.testing.assert_array_equal(load_grid(tmp_path / "abs.yml").occupancy, [[1.0, 0.0]])


def test_yaml_numbers_in_exponent_form(tmp_path: Path) -> None:
    path = write_map(tmp_path, np.zeros((1, 1), np.uint8))
    path.write_text(path.read_text().replace("resolution: 0.5", "resolution: 5e-2"))
    assert load_grid(path).spec.resolution_m == 0.05


# --- bad files --------------------------------------------------------------------------------


def npz_with(path: Path, **changes: Any) -> Path:
    arrays: dict[str, Any] = {
        "occupancy": np.zeros((2, 2), np.float32),
        "resolution": np.float64(0.1),
        "origin": np.zeros(2),
        "frame_id": np.array("map"),
        "meta": np.array("{}"),
    } | changes
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"occupancy": np.full((2, 2), np.nan, np.float32)}, "'occupancy' holds NaN"),
        ({"occupancy": np.full((2, 2), 1.5, np.float32)}, "outside [0, 1]"),
        ({"occupancy": np.zeros((2, 2))}, "dtype float64, expected float32"),
        ({"occupancy": np.zeros(4, np.float32)}, "'occupancy' has shape"),
        ({"occupancy": None}, "missing key(s) occupancy"),
        ({"meta": None, "frame_id": None}, "missing key(s) frame_id, meta"),
        ({"resolution": np.float64(-1.0)}, "resolution_m must be finite and positive"),
        ({"resolution": np.array([0.1, 0.2])}, "'resolution'"),
        ({"origin": np.array([0.0, np.inf])}, "'origin' is not finite"),
        ({"origin": np.array(["a", "b"])}, "'origin'"),
        ({"frame_id": np.array(3)}, "'frame_id'"),
        ({"meta": np.array("[1]")}, "'meta' is not a JSON object"),
        ({"meta": np.array("{nope")}, "'meta' is not valid JSON"),
        ({"meta": np.array('{"a": NaN}')}, "'meta' is not valid JSON"),
        ({"meta": np.array({"a": 1}, dtype=object)}, "'meta' is unreadable"),
        ({"meta": np.array('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}")}, "nested too deeply"),
        ({"resolution": np.float64(1e300)}, "resolution_m 1e+300 is outside"),
        ({"origin": np.array([1e308, 0.0])}, "reaches 1e+308 m from its frame's origin"),
    ],
)
def test_bad_npz(tmp_path: Path, changes: dict[str, Any], words: str) -> None:
    path = npz_with(tmp_path / "bad_grid.npz", **changes)
    with pytest.raises(GridError) as info:
        load_grid(path)
    assert "bad_grid.npz" in str(info.value) and words in str(info.value)


@pytest.mark.parametrize("content", [b"", b"not a zip at all", b"PK\x03\x04broken"])
def test_garbage_npz(tmp_path: Path, content: bytes) -> None:
    (tmp_path / "junk.npz").write_bytes(content)
    with pytest.raises(GridError, match=r"junk\.npz"):
        load_grid(tmp_path / "junk.npz")


def test_single_npy_named_npz(tmp_path: Path) -> None:
    with open(tmp_path / "one.npz", "wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(GridError, match=r"one\.npz.*single \.npy"):
        load_grid(tmp_path / "one.npz")


def bad_map_error(tmp_path: Path, image: np.ndarray | None = None, **keys: Any) -> str:
    image = np.zeros((2, 2), np.uint8) if image is None else image
    path = write_map(tmp_path, image, name="badmap", **keys)
    with pytest.raises(GridError) as info:
        load_grid(path)
    assert "badmap.yaml" in str(info.value)
    return str(info.value)


def test_missing_image(tmp_path: Path) -> None:
    message = bad_map_error(tmp_path, image_key="nowhere.pgm")
    assert "nowhere.pgm" in message and "not found" in message


def test_colour_png(tmp_path: Path) -> None:
    colour = np.zeros((2, 2, 3), np.uint8)
    colour[0, 0] = (0, 0, 255)
    message = bad_map_error(tmp_path, colour, suffix=".png")
    assert "badmap.png is in colour" in message and "grayscale" in message


def test_yaw_not_zero(tmp_path: Path) -> None:
    message = bad_map_error(tmp_path, origin=[0.0, 0.0, 0.3])
    assert "yaw is 0.3" in message


@pytest.mark.parametrize(
    ("keys", "words"),
    [
        ({"resolution": None}, "missing key 'resolution'"),
        ({"free_thresh": None}, "missing key 'free_thresh'"),
        ({"negate": None}, "'negate'"),
        ({"negate": 2}, "'negate'"),
        ({"origin": [0.0, 0.0]}, "'origin'"),
        ({"origin": [0.0, "x", 0.0]}, "'origin' is not a number"),
        ({"resolution": "fine"}, "'resolution' is not a number"),
        ({"resolution": 0.0}, "resolution_m must be finite and positive"),
        ({"resolution": math.nan}, "'resolution' is not finite"),
        ({"mode": "fancy"}, "'mode' is 'fancy'"),
        ({"free_thresh": 0.7}, "free_thresh < occupied_thresh"),
        ({"occfuse": ["x"]}, "'occfuse'"),
        ({"occfuse": {"meta": 3}}, "'occfuse'"),
    ],
)
def test_bad_map_keys(tmp_path: Path, keys: dict[str, Any], words: str) -> None:
    assert words in bad_map_error(tmp_path, **keys)


@pytest.mark.parametrize("text", ["[1, 2]", "key: [unclosed", "just words"])
def test_bad_yaml_documents(tmp_path: Path, text: str) -> None:
    (tmp_path / "odd.yaml").write_text(text)
    with pytest.raises(GridError, match=r"odd\.yaml"):
        load_grid(tmp_path / "odd.yaml")


def test_a_map_key_given_twice_is_named_in_one_line(tmp_path: Path) -> None:
    path = write_map(tmp_path, np.zeros((1, 1), np.uint8))
    path.write_text(path.read_text() + "resolution: 0.1\n")
    with pytest.raises(GridError) as err:
        load_grid(path)
    assert "key 'resolution' given twice at line" in str(err.value)
    assert "\n" not in str(err.value)


def test_undecodable_image(tmp_path: Path) -> None:
    (tmp_path / "broken.pgm").write_bytes(b"P5\nnonsense")
    doc = {"image": "broken.pgm", "resolution": 0.1, "origin": [0, 0, 0], "negate": 0}
    doc |= {"occupied_thresh": 0.65, "free_thresh": 0.196}
    (tmp_path / "broken.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(GridError, match=r"broken\.yaml.*cannot decode image broken\.pgm"):
        load_grid(tmp_path / "broken.yaml")


def test_png_without_sidecar(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "lonely.png"), np.zeros((2, 2), np.uint8))
    with pytest.raises(GridError) as info:
        load_grid(tmp_path / "lonely.png")
    assert "lonely.png" in str(info.value) and "yaml" in str(info.value).lower()


def test_sidecar_naming_another_image(tmp_path: Path) -> None:
    write_map(tmp_path, np.zeros((2, 2), np.uint8), name="pair")
    cv2.imwrite(str(tmp_path / "pair.png"), np.zeros((2, 2), np.uint8))
    with pytest.raises(GridError, match=r"pair\.png.*describes image pair\.pgm"):
        load_grid(tmp_path / "pair.png")


def test_missing_file_and_unknown_suffix(tmp_path: Path) -> None:
    with pytest.raises(GridError, match=r"absent\.npz"):
        load_grid(tmp_path / "absent.npz")
    with pytest.raises(UsageError, match=r"grid\.tif"):
        load_grid(tmp_path / "grid.tif")
    with pytest.raises(UsageError, match=r"grid\.pgm"):
        save_grid(Grid.unknown(GridSpec((0, 0), 1, (1, 1))), tmp_path / "grid.pgm")


# --- safe writes ------------------------------------------------------------------------------


def small_grid(meta: dict[str, Any] | None = None) -> Grid:
    return Grid(np.full((3, 3), 0.2), GridSpec((0, 0), 0.1, (3, 3)), meta=meta or {})


@pytest.mark.parametrize("name", ["g.npz", "g.png", "map.yaml"])
def test_existing_output_is_kept_without_overwrite(tmp_path: Path, name: str) -> None:
    first = save_grid(small_grid(), tmp_path / name)
    before = {p: p.read_bytes() for p in first}
    with pytest.raises(OutputExistsError):
        save_grid(Grid.unknown(GridSpec((0, 0), 0.1, (3, 3))), tmp_path / name)
    assert {p: p.read_bytes() for p in first} == before
    assert sorted(tmp_path.iterdir()) == sorted(first)
    save_grid(Grid.unknown(GridSpec((0, 0), 0.1, (3, 3))), tmp_path / name, overwrite=True)
    np.testing.assert_allclose(load_grid(tmp_path / name).occupancy, 0.5, atol=0.5 / 255)


def test_partial_output_is_refused_too(tmp_path: Path) -> None:
    (tmp_path / "map.pgm").write_bytes(b"someone's")
    with pytest.raises(OutputExistsError, match=r"map\.pgm"):
        save_grid(small_grid(), tmp_path / "map.yaml")
    assert [p.name for p in tmp_path.iterdir()] == ["map.pgm"]


@pytest.mark.parametrize("name", ["g.npz", "g.png", "map.yaml"])
def test_failed_write_leaves_no_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str
) -> None:
    def half_then_fail(self: Path, *args: Any, **kwargs: Any) -> None:
        self.open("wb").write(b"half")  # the temporary exists and holds part of a file
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Path, "write_text", half_then_fail)  # map YAMLs: the second file
    monkeypatch.setattr(gio, "_write_npz", lambda path, arrays: half_then_fail(path))
    with pytest.raises(GridError, match="No space left"):
        save_grid(small_grid(), tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_meta_that_is_not_json(tmp_path: Path) -> None:
    for name in ["g.npz", "g.png", "map.yaml"]:
        with pytest.raises(GridError, match="not JSON-serialisable"):
            save_grid(small_grid({"when": object()}), tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(GridError, match="cannot write"):
        save_grid(small_grid(), tmp_path / "no" / "g.npz")


def test_npz_members_have_fixed_dates(tmp_path: Path) -> None:
    save_grid(small_grid(), tmp_path / "g.npz")
    with zipfile.ZipFile(tmp_path / "g.npz") as archive:
        assert {info.date_time for info in archive.infolist()} == {(1980, 1, 1, 0, 0, 0)}
        assert all(info.compress_type == zipfile.ZIP_DEFLATED for info in archive.infolist())
