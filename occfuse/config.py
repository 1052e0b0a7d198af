"""Configuration: typed sections, validated once at load, defaults in code.

A section is a frozen dataclass whose fields carry types and defaults. :func:`parse_section`
builds one from a YAML mapping, rejecting unknown keys and wrong types with the key's full path
in the message; a YAML file only overrides what it names. :func:`to_dict` gives the effective
configuration back as plain data, to be saved beside every output.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

import yaml

from occfuse.errors import ConfigError, short_repr

T = TypeVar("T")

MAX_CONFIG_BYTES = 16 << 20
"""A YAML config larger than this is refused (it is not a config file)."""


class ConfigLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that reads ``1e-3`` as a number and refuses a key given twice.

    PyYAML follows YAML 1.1, where a float needs a dot (``1.0e-3``): ``1e-3`` would be the
    string ``'1e-3'``, and a config's ``resolution: 1e-3`` an error. YAML 1.2 (and every other
    YAML or JSON reader) takes it as a float, and so does this loader. A key given twice in one
    mapping, which PyYAML resolves silently to the last, is an error naming it.
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)  # type: ignore[no-untyped-call]
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # an unhashable key: SafeLoader's own error follows
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {short_repr(key)} given twice", key_node.start_mark
                )
        return super().construct_mapping(node, deep=deep)


class ConfigDumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that quotes a string :class:`ConfigLoader` would read as a number
    (``'1e3'``), so that what occfuse writes reads back the same."""


_EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")
for _cls in (ConfigLoader, ConfigDumper):
    _cls.add_implicit_resolver(  # type: ignore[no-untyped-call]
        "tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+0123456789")
    )


def yaml_dump(data: Any, **options: Any) -> str:
    """``data`` as YAML (:class:`ConfigDumper`; ``sort_keys=False`` unless given)."""
    return yaml.dump(data, Dumper=ConfigDumper, **{"sort_keys": False, **options})


def yaml_problem(err: yaml.YAMLError) -> str:
    """A YAML error in one line: what is wrong and where (``... at line 3, column 1``)."""
    mark = getattr(err, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    return f"{getattr(err, 'problem', None) or 'invalid YAML'}{where}"


def yaml_load(text: str) -> Any:
    """``text`` parsed by :class:`ConfigLoader` (safe: plain data only)."""
    return yaml.load(text, Loader=ConfigLoader)


def load_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a YAML mapping (:func:`yaml_load`); an empty file is an empty mapping.

    Raises
    ------
    ConfigError
        The file is missing, is not valid YAML, or is not a mapping at the top.
    """
    p = Path(path)
    try:
        with p.open("rb") as f:  # bounded: a config pointing at /dev/zero must not hang
            data = f.read(MAX_CONFIG_BYTES + 1)
        text = data.decode("utf-8")
    except FileNotFoundError as err:
        raise ConfigError("no such file", p, "check the path") from err
    except (OSError, UnicodeDecodeError, ValueError) as err:  # ValueError: a NUL in the path
        raise ConfigError(f"cannot read: {err}", p) from err
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError(f"larger than {MAX_CONFIG_BYTES >> 20} MiB, not a config file", p)
    try:
        data = yaml_load(text)
    except RecursionError as err:  # PyYAML composes nested collections recursively
        raise ConfigError("nested too deeply to be a config file", p) from err
    except yaml.YAMLError as err:
        raise ConfigError(yaml_problem(err), p, "fix the YAML syntax") from err
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"top level is a {type(data).__name__}, not a mapping", p)
    return data


def parse_section(
    cls: type[T], data: Mapping[str, Any] | None, where: str = "", source: Any = None
) -> T:
    """Build the dataclass ``cls`` from ``data``, fields not given keeping their defaults.

    Parameters
    ----------
    cls
        A dataclass whose field annotations are the allowed types: bool, int, float, str,
        Literal, tuples, lists, dicts of str, optional values and nested dataclasses.
    data
        The mapping from YAML (None means all defaults).
    where
        The key path of this section, for messages (``build_grid.laser``).
    source
        The file the mapping came from, for messages.

    Raises
    ------
    ConfigError
        An unknown key, a wrong type or a missing required key, naming the key path.
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where or 'config'}: expected a mapping, got {_show(data)}", source)
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = [k for k in data if k not in fields]
    if unknown:
        key = _join(where, str(unknown[0]))
        raise ConfigError(
            f"unknown key {key}", source, f"known keys here: {', '.join(sorted(fields)) or 'none'}"
        )
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name in data:
            values[name] = _convert(hints[name], data[name], _join(where, name), source)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"missing required key {_join(where, name)}", source)
    try:
        return cls(**values)
    except (ValueError, TypeError) as err:
        raise ConfigError(f"{where or 'config'}: {err}", source) from err


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _show(value: Any) -> str:
    return short_repr(value, 40)


def _convert(tp: Any, value: Any, where: str, source: Any) -> Any:
    origin, args = get_origin(tp), get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return _convert(arg, value, where, source)
            except ConfigError as err:
                errors.append(err)
        raise errors[0]
    if origin is Literal:
        if value in args:
            return value
        raise ConfigError(
            f"{where}: {_show(value)} is not one of {', '.join(map(repr, args))}", source
        )
    if dataclasses.is_dataclass(tp):
        return parse_section(tp, value, where, source)  # type: ignore[arg-type]
    if origin in (tuple, list):
        return _convert_sequence(tp, origin, args, value, where, source)
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {_show(value)}", source)
        kt, vt = args or (str, Any)
        return {
            _convert(kt, k, where, source): _convert(vt, v, _join(where, str(k)), source)
            for k, v in value.items()
        }
    return _convert_scalar(tp, value, where, source)


def _convert_sequence(
    tp: Any, origin: Any, args: tuple[Any, ...], value: Any, where: str, source: Any
) -> Any:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{where}: expected a list, got {_show(value)}", source)
    if origin is tuple and args and args[-1] is not Ellipsis:
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}", source)
        pairs = enumerate(zip(args, value, strict=True))
        return tuple(_convert(a, v, f"{where}[{i}]", source) for i, (a, v) in pairs)
    item = args[0] if args else Any
    out = [_convert(item, v, f"{where}[{i}]", source) for i, v in enumerate(value)]
    return tuple(out) if origin is tuple else out


def _convert_scalar(tp: Any, value: Any, where: str, source: Any) -> Any:
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if math.isfinite(value):
                return float(value)
            raise ConfigError(f"{where}: must be finite, got {value}", source)
    elif tp is str:
        if isinstance(value, str):
            return value
    elif isinstance(tp, type) and isinstance(value, tp):
        return value
    name = getattr(tp, "__name__", str(tp))
    raise ConfigError(f"{where}: expected {name}, got {_show(value)}", source)


def to_dict(section: Any) -> Any:
    """The effective configuration as plain YAML/JSON-able data."""
    if dataclasses.is_dataclass(section) and not isinstance(section, type):
        return {f.name: to_dict(getattr(section, f.name)) for f in dataclasses.fields(section)}
    if isinstance(section, (list, tuple)):
        return [to_dict(v) for v in section]
    if isinstance(section, dict):
        return {str(k): to_dict(v) for k, v in section.items()}
    return section


def dump_yaml(section: Any) -> str:
    """The effective configuration as YAML text."""
    return yaml_dump(to_dict(section), default_flow_style=None)
