"""Arrangement files: objects placed exactly, in the documented JSON format ``romannet-arrangements/1``.

.. code-block:: json

    {"format": "romannet-arrangements/1",
     "cases": [{"name": "two-arches-cylinder", "description": "...",
                "objects": [{"shape": "arch", "position": [0.02, -0.05, 0.0], "rpy_deg": [0, 0, 90],
                             "color": [0.9, 0.3, 0.2]}]}]}

- ``name`` (required, unique) and ``description`` (optional) of each case; ``objects`` a non-empty list.
- ``shape``: one of ``triangle``, ``arch``, ``half-cube``, ``plank``, ``cube``, ``long-block``,
  ``half-cylinder``, ``cylinder`` (canonical poses in :mod:`romannet.sim.shapes`).
- ``position``: [x, y, z] metres in the workspace frame (origin at the workspace centre on the table, z up);
  x and y inside the workspace (|x|, |y| <= 0.224); z is the height of the object's lowest point above the table
  (0 = resting on the table).
- ``rpy_deg``: roll, pitch, yaw in degrees applied to the canonical pose (default [0, 0, 0]).
- ``color``: RGB in [0, 1] (optional; the palette colour of the object's index otherwise).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from romannet.errors import RomannetError
from romannet.sim.config import WorkspaceConfig
from romannet.sim.shapes import PALETTE, SHAPE_NAMES

#: Arrangements are cases of the paper's workspace.
_WORKSPACE = WorkspaceConfig()

FORMAT = "romannet-arrangements/1"


@dataclass(frozen=True)
class PlacedObject:
    """One object of a case: shape name, lowest-point position (m), rotation (degrees) and colour."""

    shape: str
    position: tuple[float, float, float]
    rpy_deg: tuple[float, float, float]
    color: tuple[float, float, float]


@dataclass(frozen=True)
class ArrangementCase:
    """A named test case: the objects to place exactly."""

    name: str
    description: str
    objects: tuple[PlacedObject, ...]


def load_arrangements(path: Path | str) -> list[ArrangementCase]:
    """Read and validate an arrangement file; a bad file is refused with one line naming what is wrong."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise RomannetError(f"arrangement file not found: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RomannetError(f"{path}: not valid JSON ({exc})") from None
    return parse_arrangements(data, source=str(path))


def parse_arrangements(data: Any, source: str = "arrangements") -> list[ArrangementCase]:
    """Validate already-decoded JSON data of the ``romannet-arrangements/1`` format."""
    if not isinstance(data, dict):
        raise RomannetError(f"{source}: the top level must be an object with 'format' and 'cases'")
    if data.get("format") != FORMAT:
        raise RomannetError(f"{source}: 'format' must be '{FORMAT}', got {data.get('format')!r}")
    cases = data.get("cases")
    if not isinstance(cases, list) or not cases:
        raise RomannetError(f"{source}: 'cases' must be a non-empty list")
    parsed: list[ArrangementCase] = []
    for number, case in enumerate(cases):
        parsed.append(_parse_case(case, number, source))
    names = [case.name for case in parsed]
    duplicate = next((name for name in names if names.count(name) > 1), None)
    if duplicate is not None:
        raise RomannetError(f"{source}: case '{duplicate}' appears more than once")
    return parsed


def find_case(cases: list[ArrangementCase], name: str) -> ArrangementCase:
    """The case called ``name``; a missing one is refused with the list of known names."""
    for case in cases:
        if case.name == name:
            return case
    raise RomannetError(f"no case '{name}' (known: {', '.join(c.name for c in cases)})")


def _parse_case(case: Any, number: int, source: str) -> ArrangementCase:
    if not isinstance(case, dict):
        raise RomannetError(f"{source}: case #{number} must be an object")
    name = case.get("name")
    if not isinstance(name, str) or not name:
        raise RomannetError(f"{source}: case #{number}: missing key 'name'")
    where = f"{source}: case '{name}'"
    unknown = sorted(set(case) - {"name", "description", "objects"})
    if unknown:
        raise RomannetError(f"{where}: unknown key '{unknown[0]}'")
    description = case.get("description", "")
    if not isinstance(description, str):
        raise RomannetError(f"{where}: 'description' must be a string")
    objects = case.get("objects")
    if not isinstance(objects, list) or not objects:
        raise RomannetError(f"{where}: missing key 'objects' (a non-empty list)")
    placed = tuple(_parse_object(obj, index, where) for index, obj in enumerate(objects))
    return ArrangementCase(name=name, description=description, objects=placed)


def _parse_object(obj: Any, index: int, where: str) -> PlacedObject:
    where = f"{where}, object {index}"
    if not isinstance(obj, dict):
        raise RomannetError(f"{where}: must be an object")
    unknown = sorted(set(obj) - {"shape", "position", "rpy_deg", "color"})
    if unknown:
        raise RomannetError(f"{where}: unknown key '{unknown[0]}'")
    for key in ("shape", "position"):
        if key not in obj:
            raise RomannetError(f"{where}: missing key '{key}'")
    shape = obj["shape"]
    if shape not in SHAPE_NAMES:
        raise RomannetError(f"{where}: unknown shape {shape!r} (expected one of {', '.join(SHAPE_NAMES)})")
    position = _triple(obj["position"], "position", where)
    if not _WORKSPACE.contains(position[0], position[1]):
        raise RomannetError(
            f"{where}: position ({position[0]}, {position[1]}) is outside the workspace "
            f"(x {_WORKSPACE.x[0]}..{_WORKSPACE.x[1]}, y {_WORKSPACE.y[0]}..{_WORKSPACE.y[1]} m)"
        )
    if position[2] < 0:
        raise RomannetError(f"{where}: position z {position[2]} is below the table (z is the lowest point, >= 0)")
    rpy = _triple(obj.get("rpy_deg", [0, 0, 0]), "rpy_deg", where)
    if "color" in obj:
        color = _triple(obj["color"], "color", where)
        if not all(0.0 <= c <= 1.0 for c in color):
            raise RomannetError(f"{where}: 'color' values must lie in [0, 1]")
    else:
        color = PALETTE[index % len(PALETTE)]
    return PlacedObject(shape=shape, position=position, rpy_deg=rpy, color=color)


def _triple(value: Any, key: str, where: str) -> tuple[float, float, float]:
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        raise RomannetError(f"{where}: '{key}' must be a list of 3 numbers, got {value!r}")
    if not all(math.isfinite(v) for v in value):
        raise RomannetError(f"{where}: '{key}' must be finite, got {value!r}")
    return (float(value[0]), float(value[1]), float(value[2]))
