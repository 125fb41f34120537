"""Plain-data round trips for the world's configuration objects.

Recordings store their arena, rangefinder and noise models as JSON, and
scenario files describe them in TOML; both go through :func:`to_dict` and
:func:`from_dict`, so there is one definition of what each object's fields are.

Every map has a tagged form: the arena, a polygon map (its boundary,
obstacles, walls and circles), an occupancy grid and a scene file with its
sliced grid. A grid's cells are written as a compact text field
(``cells_zlib``: the ``int8`` cells, row 0 at the lowest ``y``, zlib-compressed
and base64-encoded, with their ``shape``) so a 400 x 400 map stays a few
kilobytes of JSON; :meth:`~filter_zoo.world.recording.Recording.save` moves
them into an ``.npz`` array instead (:func:`split_cells`).
"""

from __future__ import annotations

import base64
import binascii
import dataclasses
import zlib
from collections import ChainMap
from typing import Any

import numpy as np

from filter_zoo.world.maps.arena import Arena, Cylinder
from filter_zoo.world.maps.grid import MAX_GRID_CELLS, OccupancyGrid
from filter_zoo.world.maps.polygon import PolygonMap
from filter_zoo.world.scenes.scene_map import SceneMap
from filter_zoo.world.sensors.lidar import Lidar
from filter_zoo.world.sensors.noise import RANGE_NOISES, OdometryNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder

_WORLD_TYPES: dict[str, type] = {
    "arena": Arena,
    "cylinder": Cylinder,
    "rangefinder": Rangefinder,
    "odometry": OdometryNoise,
    "polygon-map": PolygonMap,
    "occupancy-grid": OccupancyGrid,
    "scene-map": SceneMap,
    "lidar": Lidar,
}
#: The ``type`` tag of each configuration class, as written in files: the world's
#: classes and every registered range noise (a live view of
#: :data:`~filter_zoo.world.sensors.noise.RANGE_NOISES`, so a noise model
#: registered later is read and written too).
CONFIG_TYPES: ChainMap[str, type] = ChainMap(_WORLD_TYPES, RANGE_NOISES)
#: Tags earlier versions wrote, read as their current name.
LEGACY_TAGS = {"scene-world": "scene-map"}


def tag_of(cls: type) -> str | None:
    """The ``type`` tag :func:`to_dict` writes for ``cls``, or ``None`` if it has none."""
    return next((tag for tag, known in CONFIG_TYPES.items() if known is cls), None)


def type_tag(data: dict[str, Any]) -> Any:
    """The ``type`` tag of tagged data, a legacy spelling read as its current name."""
    tag = data.get("type")
    return LEGACY_TAGS.get(tag, tag) if isinstance(tag, str) else tag


#: The map classes a recording's or a scenario's ``arena`` may be.
MAP_TYPES = (Arena, PolygonMap, OccupancyGrid, SceneMap)
_TUPLE_FIELDS = ("centre", "beam_angles", "order", "origin")


def _grid_to_dict(grid: OccupancyGrid) -> dict[str, Any]:
    cells = np.ascontiguousarray(grid.cells, dtype=np.int8)
    return {
        "type": "occupancy-grid",
        "shape": list(cells.shape),
        "cells_zlib": base64.b64encode(zlib.compress(cells.tobytes(), 9)).decode("ascii"),
        "resolution": grid.resolution,
        "origin": list(grid.origin),
        "robot_radius": grid.robot_radius,
    }


def _grid_cells(data: dict[str, Any], where: str) -> np.ndarray:
    """Decode ``cells_zlib`` of shape ``shape`` (or take a ``cells`` array / nested list), capped at MAX_GRID_CELLS."""
    if "cells" in data:
        cells = np.asarray(data["cells"])
        if cells.size > MAX_GRID_CELLS:
            raise ValueError(f"{where}.cells has {cells.size} cells, more than {MAX_GRID_CELLS}")
        return cells
    shape = data.get("shape")
    if (
        not isinstance(shape, list)
        or len(shape) != 2
        or not all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in shape)
    ):
        raise ValueError(f"{where}.shape must be [rows, columns] of positive integers, got {shape!r}")
    if shape[0] * shape[1] > MAX_GRID_CELLS:
        raise ValueError(f"{where}.shape {shape} has more than {MAX_GRID_CELLS} cells")
    text = data.get("cells_zlib")
    if not isinstance(text, str):
        raise ValueError(f"{where}.cells_zlib must be base64 text, got {type(text).__name__}")
    try:
        # max_length stops a small, highly compressed field from unpacking to gigabytes.
        inflater = zlib.decompressobj()
        raw = inflater.decompress(base64.b64decode(text, validate=True), shape[0] * shape[1] + 1)
    except (binascii.Error, zlib.error) as error:
        raise ValueError(f"{where}.cells_zlib is not zlib-compressed base64 ({error})") from None
    expected = shape[0] * shape[1]
    if len(raw) != expected or inflater.unconsumed_tail:
        held = f"more than {expected}" if len(raw) > expected or inflater.unconsumed_tail else str(len(raw))
        raise ValueError(f"{where}.cells_zlib holds {held} cells, not {shape[0]} x {shape[1]}")
    return np.frombuffer(raw, dtype=np.int8).reshape(shape)


def split_cells(data: Any, arrays: dict[str, np.ndarray], key: str = "arena_cells") -> Any:
    """Move a tagged map's grid cells into ``arrays[key]`` (for an ``.npz``); returns the dict without them.

    The dict keeps ``"cells_array": key`` in their place; :func:`join_cells` reverses it.
    """
    if not isinstance(data, dict):
        return data
    if data.get("type") == "occupancy-grid":
        arrays[key] = _grid_cells(data, key)
        return {k: v for k, v in data.items() if k not in ("cells_zlib", "shape")} | {"cells_array": key}
    if type_tag(data) == "scene-map":
        return {**data, "grid": split_cells(data["grid"], arrays, key)}
    return data


def join_cells(data: Any, arrays: Any) -> Any:
    """Put back cells :func:`split_cells` moved into ``arrays`` (anything indexable by name)."""
    if not isinstance(data, dict):
        return data
    if data.get("type") == "occupancy-grid" and "cells_array" in data:
        key = data["cells_array"]
        return {k: v for k, v in data.items() if k != "cells_array"} | {"cells": arrays[key]}
    if type_tag(data) == "scene-map" and isinstance(data.get("grid"), dict):
        return {**data, "grid": join_cells(data["grid"], arrays)}
    return data


def to_dict(obj: Any) -> Any:
    """A JSON/TOML-friendly nested dict with a ``type`` tag for each configuration object."""
    if isinstance(obj, OccupancyGrid):
        return _grid_to_dict(obj)
    tag = tag_of(type(obj))
    if tag is not None:
        out: dict[str, Any] = {"type": tag}
        for f in dataclasses.fields(obj):
            # Derived fields (a polygon map's segment array) are rebuilt by the constructor.
            if f.init:
                out[f.name] = to_dict(getattr(obj, f.name))
        return out
    if isinstance(obj, (tuple, list)):
        return [to_dict(item) for item in obj]
    if hasattr(obj, "item"):
        return obj.item()
    return obj


def from_dict(data: Any, expected: type | None = None, where: str = "config") -> Any:
    """Rebuild objects written by :func:`to_dict`.

    Parameters
    ----------
    data : dict
        Must carry a ``type`` tag unless ``expected`` says what it is.
    expected : type, optional
        The class the data must describe (any map class accepts every map type).
    where : str
        Dotted location used in error messages (``scenario.truth.noise``).

    Raises
    ------
    ValueError
        Unknown ``type`` or key; the message names the location and the allowed values.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a table, got {data!r}")
    tag = type_tag(data)
    if tag is None and expected is not None:
        cls = expected
    elif tag in CONFIG_TYPES:
        cls = CONFIG_TYPES[tag]
    else:
        allowed = sorted(CONFIG_TYPES) if expected is None else [tag_of(expected) or expected.__name__]
        raise ValueError(f"{where}.type = {tag!r} is not one of {allowed}")
    if expected is not None and cls is not expected and not _compatible(cls, expected):
        raise ValueError(f"{where}.type = {tag!r} is not allowed here; expected {tag_of(expected)!r}")
    if cls is OccupancyGrid:
        return _grid_from_dict(data, where)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key == "type":
            continue
        if key not in names:
            raise ValueError(f"{where}.{key} is not a field of {tag_of(cls)}; allowed: {sorted(names)}")
        if key in ("cylinders", "circles"):
            value = tuple(from_dict(item, Cylinder, f"{where}.{key}[{i}]") for i, item in enumerate(value))
        elif key == "noise":
            value = from_dict(value, None, f"{where}.noise")
        elif key == "grid":
            value = from_dict(value, OccupancyGrid, f"{where}.grid")
        elif key in _TUPLE_FIELDS and value is not None:
            value = tuple(value)
        kwargs[key] = value
    return cls(**kwargs)


def _grid_from_dict(data: dict[str, Any], where: str) -> OccupancyGrid:
    allowed = {"type", "shape", "cells_zlib", "cells", "resolution", "origin", "robot_radius"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"{where}.{unknown[0]} is not a field of occupancy-grid; allowed: {sorted(allowed)}")
    for key in ("resolution", "origin"):
        if key not in data:
            raise ValueError(f"{where}.{key} is missing")
    cells = _grid_cells(data, where)
    origin = data["origin"]
    return OccupancyGrid(
        cells,
        data["resolution"],
        tuple(origin) if isinstance(origin, list) else origin,
        data.get("robot_radius", 0.0525),
    )


def _compatible(cls: type, expected: type) -> bool:
    """Whether data tagged as ``cls`` may stand where ``expected`` is asked: any map for a map, any noise for a noise."""
    if cls in MAP_TYPES and expected in MAP_TYPES:
        return True
    noises = set(RANGE_NOISES.values())
    return cls in noises and expected in noises
