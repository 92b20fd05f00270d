"""Typed configuration: dataclasses built from nested mappings (TOML presets) and ``key=value`` overrides.

Every layer declares its own frozen dataclass; this module only knows how to fill one from a mapping, refuse
unknown keys and wrong types with one line that names the key, apply dotted overrides (to the mapping, before the
one build) and write it back out, with the provenance of the command that wrote it under a key of its own.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from romannet.errors import RomannetError
from romannet.files import write_text_atomically

T = TypeVar("T")

#: The top-level key of a saved config.json that says what wrote it (``romannet.provenance``): no configuration
#: key, so readers of a saved configuration drop it.
PROVENANCE = "provenance"


def build(cls: type[T], data: Mapping[str, Any], where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``; missing keys take the field defaults.

    Raises RomannetError naming the dotted key (``where`` prefixes it) for an unknown key or a value of the
    wrong type.
    """
    if not isinstance(data, Mapping):
        raise RomannetError(f"config {where or '(root)'}: expected a table, got {type(data).__name__}")
    fields = _field_types(cls)
    unknown = sorted(set(data) - set(fields))
    if unknown:
        key = _join(where, unknown[0])
        raise RomannetError(f"unknown config key '{key}' (known here: {', '.join(sorted(fields))})")
    values = {name: _coerce(fields[name], data[name], _join(where, name)) for name in data}
    try:
        return cls(**values)
    except ValueError as exc:  # a section's own check of its values
        raise RomannetError(f"config {where or '(root)'}: {exc}") from None


@dataclasses.dataclass(frozen=True)
class Override:
    """One assignment of a configuration key: its dotted path, the value, and the assignment as given (for
    messages)."""

    path: tuple[str, ...]
    value: Any
    text: str


def parse_override(cls: type, assignment: str | tuple[str, Any]) -> Override:
    """``dotted.key=value`` (the value parsed as TOML, else a string) or a ``(dotted.key, value)`` pair (the value
    as it is), checked against the fields of dataclass ``cls``: an unknown key is refused naming it."""
    if isinstance(assignment, str):
        key, sep, text = assignment.partition("=")
        if not sep or not key.strip():
            raise RomannetError(f"override '{assignment}' is not of the form key=value")
        value = _parse_value(text.strip())
    else:
        key, value = assignment
        assignment = f"{key}={value}"
    parts = key.strip().split(".")
    table = cls
    for depth, part in enumerate(parts[:-1]):
        table = _field_types(table).get(part)
        if not _is_table(table):
            raise RomannetError(f"unknown config key '{'.'.join(parts[: depth + 1])}' in override '{assignment}'")
    if parts[-1] not in _field_types(table):
        raise RomannetError(f"unknown config key '{key.strip()}' in override '{assignment}'")
    return Override(tuple(parts), value, assignment)


def apply_overrides(cls: type, data: Mapping[str, Any], overrides: Iterable[Override]) -> dict[str, Any]:
    """``data`` (what ``build(cls, data)`` takes) with the overrides' values set, in order, each at its key (a
    table the key passes through and ``data`` lacks is added; ``data`` itself is left as it was).

    A value an override replaces is checked first, with the table it stands in (that table's own checks
    included; at the top, the value alone), and so is a table it passes through: a wrong value is refused even
    when a later override replaces it, as if every override were built in turn."""
    result = dict(data)
    for item in overrides:
        node, table, where = result, cls, ""
        for part in item.path[:-1]:
            table, where = _field_types(table)[part], _join(where, part)
            child = node.get(part, {})
            if not isinstance(child, Mapping):
                _coerce(table, child, where)  # raises: not a table
            node[part] = dict(child)
            node = node[part]
        key = item.path[-1]
        if key in node:
            if where:
                build(table, node, where)
            else:
                _coerce(_field_types(table)[key], node[key], key)
        node[key] = item.value
    return result


def override(config: T, assignment: str) -> T:
    """Return ``config`` with one ``dotted.key=value`` applied; the value is parsed as TOML, else a string."""
    cls = type(config)
    return build(cls, apply_overrides(cls, as_dict(config), [parse_override(cls, assignment)]))


def as_dict(config: Any) -> dict[str, Any]:
    """The dataclass as nested plain dicts/lists (tuples become lists), ready for JSON or TOML."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def load_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file, refusing a missing or malformed one with a one-line error."""
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise RomannetError(f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise RomannetError(f"config file {path} is not valid TOML: {exc}") from None


def save_json(config: Any, path: Path, provenance: list[dict[str, Any]] | None = None) -> None:
    """Write the resolved configuration beside a run so that it can be reproduced exactly (atomically: a crash
    leaves the old file or the new one), with ``provenance``, the records of the commands that wrote the folder,
    under ``PROVENANCE``."""
    data = as_dict(config)
    if provenance is not None:
        data[PROVENANCE] = provenance
    write_text_atomically(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def without_provenance(data: Mapping[str, Any]) -> dict[str, Any]:
    """A saved config.json's data, its configuration alone."""
    return {key: value for key, value in data.items() if key != PROVENANCE}


def saved_provenance(path: Path) -> list[dict[str, Any]]:
    """The provenance records of the config.json at ``path`` (none for a file without them, or no file)."""
    try:
        records = json.loads(path.read_text()).get(PROVENANCE, [])
    except (OSError, ValueError, AttributeError):
        return []
    return records if isinstance(records, list) else [records]


def at_least(section: Any, minimum: float, *names: str) -> None:
    """A section's range check (from its ``__post_init__``): each field of ``names`` is a finite number >= ``minimum``.
    Raises ValueError naming the field, which ``build`` turns into a one-line error naming the section."""
    _check(section, names, lambda value: value >= minimum, f">= {minimum}")


def above(section: Any, minimum: float, *names: str) -> None:
    """As ``at_least``, for fields that must be > ``minimum``."""
    _check(section, names, lambda value: value > minimum, f"> {minimum}")


def within(section: Any, low: float, high: float, *names: str, below_high: bool = False) -> None:
    """As ``at_least``, for fields in [``low``, ``high``] (``below_high``: [``low``, ``high``))."""
    if below_high:
        _check(section, names, lambda value: low <= value < high, f"in [{low}, {high})")
    else:
        _check(section, names, lambda value: low <= value <= high, f"in [{low}, {high}]")


def _check(section: Any, names: Iterable[str], holds: Any, wanted: str) -> None:
    for name in names:
        value = getattr(section, name)
        if not (math.isfinite(value) and holds(value)):
            raise ValueError(f"{name} must be {wanted}, got {value}")


def _field_types(cls: type) -> dict[str, Any]:
    """The resolved type of each field of dataclass ``cls``."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _is_table(hint: Any) -> bool:
    """Whether a field of this type is a table of further keys (a nested dataclass)."""
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _coerce(hint: Any, value: Any, key: str) -> Any:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return build(hint, value, key)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return None
        for option in options:
            if option is type(None):
                continue
            try:
                return _coerce(option, value, key)
            except RomannetError:
                continue
        raise RomannetError(f"config key '{key}': {value!r} is not a {_name(hint)}")
    if origin is typing.Literal:
        if value not in typing.get_args(hint):
            choices = ", ".join(repr(v) for v in typing.get_args(hint))
            raise RomannetError(f"config key '{key}': {value!r} is not one of {choices}")
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise RomannetError(f"config key '{key}': expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{key}[{n}]") for n, v in enumerate(value))
        if len(args) != len(value):
            raise RomannetError(f"config key '{key}': expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(a, v, f"{key}[{n}]") for n, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin is dict:
        key_type, value_type = typing.get_args(hint)
        if not isinstance(value, Mapping):
            raise RomannetError(f"config key '{key}': expected a table, got {value!r}")
        return {_coerce(key_type, k, key): _coerce(value_type, v, f"{key}.{k}") for k, v in value.items()}
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise RomannetError(f"config key '{key}': expected a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise RomannetError(f"config key '{key}': expected an integer, got {value!r}")
        return value
    if hint in (bool, str):
        if not isinstance(value, hint):
            raise RomannetError(f"config key '{key}': expected {hint.__name__}, got {value!r}")
        return value
    raise TypeError(f"unsupported config type {hint!r} for '{key}'")


def _name(hint: Any) -> str:
    return getattr(hint, "__name__", str(hint))


def first_difference(a: Any, b: Any, fallback: Any = None, key: str = "") -> tuple[str, Any, Any] | None:
    """The first dotted key at which two JSON values differ, with both values, or None; a key missing from ``a``
    takes its value in ``fallback`` (the same layout)."""
    if isinstance(a, dict) and isinstance(b, dict):
        fallback = fallback if isinstance(fallback, dict) else {}
        for name in sorted(set(a) | set(b)):
            was = a[name] if name in a else fallback.get(name)
            found = first_difference(was, b.get(name), fallback.get(name), f"{key}.{name}" if key else name)
            if found is not None:
                return found
        return None
    return None if a == b else (key, a, b)
