"""Typed configuration: unknown keys, wrong types and bad YAML give errors naming the key."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pytest
from hypothesis import given
from hypothesis import strategies as st

from occfuse.config import dump_yaml, load_yaml, parse_section, to_dict
from occfuse.errors import ConfigError


@dataclass(frozen=True)
class Laser:
    max_range: float = 8.0
    weight: float = 1.0
    topic: str | None = None


@dataclass(frozen=True)
class Build:
    resolution: float = 0.05
    sensors: tuple[str, ...] = ("laser",)
    origin: tuple[float, float] | None = None
    mode: Literal["bayes", "max"] = "bayes"
    laser: Laser = field(default_factory=Laser)
    steps: int = 3


def test_defaults_and_overrides() -> None:
    cfg = parse_section(Build, {"resolution": 0.1, "laser": {"max_range": 30}})
    assert cfg.resolution == 0.1
    assert cfg.laser.max_range == 30.0 and isinstance(cfg.laser.max_range, float)
    assert cfg.laser.weight == 1.0 and cfg.steps == 3 and cfg.sensors == ("laser",)
    assert parse_section(Build, None) == Build()


def test_unknown_key_names_its_path(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown key laser\.max_rnge") as info:
        parse_section(Build, {"laser": {"max_rnge": 3}}, source=tmp_path / "c.yaml")
    assert "c.yaml" in str(info.value) and "max_range" in str(info.value)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"resolution": "fine"}, r"resolution: expected float"),
        ({"steps": 2.5}, r"steps: expected int"),
        ({"steps": True}, r"steps: expected int"),
        ({"origin": [1.0]}, r"origin: expected 2 values"),
        ({"origin": [1.0, "a"]}, r"origin\[1\]: expected float"),
        ({"mode": "min"}, r"mode: 'min' is not one of"),
        ({"laser": 3}, r"laser: expected a mapping"),
        ({"resolution": float("nan")}, r"resolution: must be finite"),
        ({"sensors": "laser"}, r"sensors: expected a list"),
    ],
)
def test_wrong_types(data: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_section(Build, data)


def test_load_yaml_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="line") as info:
        load_yaml(bad)
    assert str(bad) in str(info.value)
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="not a mapping"):
        load_yaml(lst)
    with pytest.raises(ConfigError, match="no such file"):
        load_yaml(tmp_path / "missing.yaml")
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert load_yaml(empty) == {}
    tagged = tmp_path / "tag.yaml"
    tagged.write_text("a: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ConfigError):
        load_yaml(tagged)


def test_effective_config_round_trips(tmp_path: Path) -> None:
    cfg = parse_section(Build, {"origin": [1, 2], "laser": {"topic": "/base_scan"}})
    path = tmp_path / "effective.yaml"
    path.write_text(dump_yaml(cfg))
    assert parse_section(Build, load_yaml(path)) == cfg
    assert to_dict(cfg)["laser"]["topic"] == "/base_scan"


@given(st.dictionaries(st.text(min_size=1, max_size=8), st.integers() | st.text() | st.none()))
@pytest.mark.slow
def test_random_mappings_give_config_or_config_error(data: dict[str, object]) -> None:
    try:
        parse_section(Build, data)
    except ConfigError as err:
        assert "\n" not in str(err)


@pytest.mark.parametrize(
    ("text", "value"),
    [("1e-3", 1e-3), ("2E+5", 2e5), ("-1.5e2", -150.0), ("1.0e3", 1000.0), ("7", 7.0)],
)
def test_numbers_in_exponent_notation_are_floats(tmp_path: Path, text: str, value: float) -> None:
    # YAML 1.1 (PyYAML's) reads 1e-3 and 1.0e3 as strings; every other reader takes numbers
    path = tmp_path / "c.yaml"
    path.write_text(f"resolution: {text}\nlaser: {{max_range: {text}}}\n")
    cfg = parse_section(Build, load_yaml(path), "", path)
    assert cfg.resolution == value and isinstance(cfg.resolution, float)
    assert cfg.laser.max_range == value
    path.write_text("laser: {topic: 1e3x}\n")  # not a number: stays a string
    assert parse_section(Build, load_yaml(path)).laser.topic == "1e3x"


def test_a_key_given_twice_is_an_error_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text("laser:\n  weight: 1.0\n  topic: /scan\n  weight: 3.0\n")
    with pytest.raises(ConfigError, match=r"key 'weight' given twice at line 4, column 3"):
        load_yaml(path)
    path.write_text("- {a: 1, a: 2}\n")
    with pytest.raises(ConfigError, match="key 'a' given twice at line 1"):
        load_yaml(path)


def test_what_occfuse_writes_reads_back_the_same(tmp_path: Path) -> None:
    # a string that looks like an exponent number is quoted when written (a topic, a frame)
    cfg = Build(laser=Laser(topic="1e3"), resolution=1e-7)
    path = tmp_path / "c.yaml"
    path.write_text(dump_yaml(cfg))
    assert "'1e3'" in path.read_text()
    assert parse_section(Build, load_yaml(path)) == cfg
