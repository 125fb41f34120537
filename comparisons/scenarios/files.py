"""Scenario files (TOML): one schema, checked in full before anything is built.

A scenario file holds the keys of :meth:`~filter_zoo.comparisons.scenarios.Scenario.to_dict`
at top level, or under a ``[scenario]`` table; see
``comparisons/scenarios/examples/tracking-rule-based.toml``.

Validation uses the estimators' declarative constraints
(:mod:`filter_zoo.estimators.parameters`), so parameters and scenario files
speak one language:

* top-level values: :data:`TOP_LEVEL` (the name and the world must be safe
  folder names, the duration within
  :data:`~filter_zoo.comparisons.scenarios.model.MAX_DURATION`, ...);
* your own world: ``map`` (a map_server or polygon map file, an inline
  polygon map, the office, or a PyBullet scene sliced into the estimators'
  grid), ``lidar``, ``measurement`` and ``motion`` (amcl's odometry models,
  :mod:`~filter_zoo.comparisons.scenarios.motion`), read by
  :mod:`~filter_zoo.comparisons.scenarios.file_tables` (see
  ``comparisons/scenarios/examples/office.toml``); ``arena`` may also be any map's
  tagged table as :meth:`Scenario.to_dict` writes it;
* tables (``arena``, ``rangefinder``, ``odometry``, ``controller``, ``start``,
  ``prior``, ``model.*``, ``kidnap``): the fields of the class each describes,
  each value's shape read from that class's type hints (``tuple[float, float]``
  is two finite numbers, ``tuple[Cylinder, ...]`` a list of tables, ...), so a
  new world field needs no schema edit. Values are then checked by the world
  classes themselves.

Every error is one ``ValueError`` line naming the file, the dotted key and the
value. The file must be UTF-8 and at most :data:`MAX_FILE_BYTES`; deeply nested
arrays get a clear line instead of a ``RecursionError``.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from filter_zoo.comparisons.scenarios.builtins import SCENARIOS
from filter_zoo.comparisons.scenarios.file_tables import (
    base_directory,
    lidar_from_table,
    map_from_table,
    measurement_from_table,
)
from filter_zoo.comparisons.scenarios.model import (
    CONTROLLERS,
    SCENARIO_CONSTRAINTS,
    PriorSpec,
    Scenario,
    StartDistribution,
)
from filter_zoo.comparisons.scenarios.motion import motion_from_table
from filter_zoo.comparisons.scenarios.sensors import braitenberg_for
from filter_zoo.estimators.parameters import Boolean, Constraint, Interval, Options, Text, Vector, check_value
from filter_zoo.world.config import CONFIG_TYPES, from_dict, to_dict
from filter_zoo.world.integrators import INTEGRATORS
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.maps.protocol import Map
from filter_zoo.world.sensors.noise import OdometryNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder
from filter_zoo.world.simulation import RAY_CASTERS
from filter_zoo.world.validation import quoted

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

#: Largest scenario file read (bytes); real ones are about 2 kB.
MAX_FILE_BYTES = 1_000_000

#: Constraints of the top-level values of a scenario file.
TOP_LEVEL: dict[str, list[Constraint]] = {
    "name": SCENARIO_CONSTRAINTS["name"],
    "description": [Text()],
    "duration": SCENARIO_CONSTRAINTS["duration"],
    "dt": SCENARIO_CONSTRAINTS["dt"],
    "ray_caster": [Options(tuple(RAY_CASTERS))],
    "integrator": [Options(tuple(INTEGRATORS))],
    "recordings_from": SCENARIO_CONSTRAINTS["name"],
}
#: Top-level keys of earlier versions, read under their current names.
LEGACY_KEYS = {"sensor": "ray_caster", "world": "recordings_from"}
#: The class each top-level table describes (``controller`` by its ``type``, ``model`` and ``kidnap`` below).
TABLES: dict[str, type] = {
    "arena": Arena,
    "rangefinder": Rangefinder,
    "odometry": OdometryNoise,
    "start": StartDistribution,
    "prior": PriorSpec,
}
_MODEL_TABLES: dict[str, type] = {"rangefinder": Rangefinder, "odometry": OdometryNoise}
_POSE: list[Constraint] = [Vector(3, Interval(float))]
_KIDNAP: dict[str, list[Constraint]] = {"time": [Interval(float)], "pose": _POSE}
_WORLD_TABLES = ("map", "lidar", "measurement", "motion")
_ALLOWED = sorted([*TOP_LEVEL, "base", *TABLES, "controller", "model", "kidnap", "readings", *_WORLD_TABLES])

_SCALARS: dict[type, list[Constraint]] = {
    float: [Interval(float)],
    int: [Interval(int)],
    bool: [Boolean()],
    str: [Text()],
}


# --------------------------------------------------------------------- shapes from type hints
def _field_shapes(cls: type) -> dict[str, Any]:
    """Each dataclass field's expected shape: a constraint list, a dataclass (a table), or ``[dataclass]``.

    A class's own ``_field_constraints`` (declared once, used by its constructor too) come first.
    """
    hints = typing.get_type_hints(cls)
    declared = getattr(cls, "_field_constraints", {})
    shapes: dict[str, Any] = {}
    for item in dataclasses.fields(cls):
        hint = hints[item.name]
        if item.name in declared:
            shapes[item.name] = declared[item.name]
        elif hint in _SCALARS:
            shapes[item.name] = _SCALARS[hint]
        elif typing.get_origin(hint) is tuple:
            args = typing.get_args(hint)
            element = args[0]
            if dataclasses.is_dataclass(element):
                shapes[item.name] = [element]
            else:
                length = None if len(args) == 2 and args[1] is Ellipsis else len(args)
                shapes[item.name] = [Vector(length, _SCALARS.get(element, [Interval(float)])[0])]
        else:
            shapes[item.name] = hint  # a nested table (a dataclass, or a noise model tagged by its type)
    return shapes


def _require_table(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a table, got {quoted(value)}")
    return value


def _check_fields(table: Any, cls: type, where: str) -> None:
    """Check every key of ``table`` against the fields of ``cls`` (recursively); ``type`` tags are left to the builder."""
    table = _require_table(table, where)
    shapes = _field_shapes(cls)
    for key, value in table.items():
        if key == "type":
            continue
        if key not in shapes:
            raise ValueError(f"{where}.{key} is not allowed; allowed keys: {sorted(shapes)}")
        shape = shapes[key]
        if isinstance(shape, list) and shape and isinstance(shape[0], type):
            if not isinstance(value, list):
                raise ValueError(f"{where}.{key} must be a list of tables, got {quoted(value)}")
            for index, item in enumerate(value):
                _check_fields(item, shape[0], f"{where}.{key}[{index}]")
        elif isinstance(shape, list):
            check_value(where, key, value, shape, ".")
        elif isinstance(shape, type) and dataclasses.is_dataclass(shape):
            _check_fields(value, shape, f"{where}.{key}")
        else:
            inner = _require_table(value, f"{where}.{key}")
            tag = inner.get("type")
            tagged = CONFIG_TYPES.get(tag) if isinstance(tag, str) else None
            if tagged is not None:
                _check_fields(inner, tagged, f"{where}.{key}")


def check_document(data: Any, where: str = "scenario") -> None:
    """Check a scenario file's parsed contents against the schema, building nothing.

    Raises
    ------
    ValueError
        Naming the dotted key and the value (``scenario.arena.centre must be 2
        values, each a finite number, got 1``).
    """
    data = _require_table(data, where)
    for key in data:
        if key not in _ALLOWED:
            raise ValueError(f"{where}.{key} is not allowed; allowed keys: {_ALLOWED}")
    if "name" not in data:
        raise ValueError(f"{where}.name is missing; every scenario needs a name")
    for key, constraints in TOP_LEVEL.items():
        if key in data:
            check_value(where, key, data[key], constraints, ".")
    if "base" in data:
        # Read now, not at import: scenarios registered since are bases too.
        check_value(where, "base", data["base"], [Options(tuple(SCENARIOS))], ".")
    for key, cls in TABLES.items():
        if key == "arena" and _tagged_map(data.get(key)):
            continue  # any map's tagged table, checked by its class when built
        if key in data:
            _check_fields(data[key], cls, f"{where}.{key}")
    if "map" in data and "arena" in data:
        raise ValueError(f"{where}.map and {where}.arena both name the world; give one")
    if "controller" in data:
        table = _require_table(data["controller"], f"{where}.controller")
        check_value(f"{where}.controller", "type", table.get("type"), [Options(tuple(sorted(CONTROLLERS)))], ".")
        _check_fields(table, CONTROLLERS[table["type"]], f"{where}.controller")
    if "model" in data:
        table = _require_table(data["model"], f"{where}.model")
        for key, value in table.items():
            if key == "map":
                continue  # a map table, read by scenario_worlds
            if key not in _MODEL_TABLES:
                raise ValueError(f"{where}.model.{key} is not allowed; allowed keys: {sorted([*_MODEL_TABLES, 'map'])}")
            _check_fields(value, _MODEL_TABLES[key], f"{where}.model.{key}")
    if "kidnap" in data:
        table = _require_table(data["kidnap"], f"{where}.kidnap")
        for key, value in table.items():
            if key not in _KIDNAP:
                raise ValueError(f"{where}.kidnap.{key} is not allowed; allowed keys: {sorted(_KIDNAP)}")
            check_value(f"{where}.kidnap", key, value, _KIDNAP[key], ".")
        if "time" not in table:
            raise ValueError(f"{where}.kidnap.time is missing (seconds in (0, duration])")


# --------------------------------------------------------------------- building
def _plain(table: Mapping[str, Any]) -> dict[str, Any]:
    """A table's values with lists as tuples (the world's dataclasses take tuples)."""
    return {key: tuple(value) if isinstance(value, list) else value for key, value in table.items()}


def _tagged_map(table: Any) -> bool:
    return isinstance(table, Mapping) and table.get("type") in (
        "polygon-map",
        "occupancy-grid",
        "scene-map",
        "scene-world",
    )


def _map_or_tagged(table: Any, where: str, base_dir: Path | None) -> tuple[Map, Map | None]:
    """``(map, assumed map)`` of a ``[map]`` table or a map's tagged table."""
    if isinstance(table, Mapping) and "type" in table:
        return from_dict(dict(table), Arena, where), None
    return map_from_table(table, where, base_dir)


def _world_kwargs(data: Mapping[str, Any], prefix: str, base_dir: Path | None, base: Scenario | None) -> dict:
    """The scenario fields the ``map``, ``arena``, ``lidar``, ``rangefinder`` and ``measurement`` tables give."""
    kwargs: dict[str, Any] = {}
    if "map" in data or _tagged_map(data.get("arena")):
        key = "map" if "map" in data else "arena"
        kwargs["arena"], assumed = _map_or_tagged(data[key], f"{prefix}{key}", base_dir)
        if assumed is not None:
            kwargs["assumed_map"] = assumed
    elif "arena" in data:
        kwargs["arena"] = from_dict(dict(data["arena"]), Arena, f"{prefix}arena")
    if "map" in data.get("model", {}):
        kwargs["assumed_map"], _ = _map_or_tagged(data["model"]["map"], f"{prefix}model.map", base_dir)
    lidar = base.lidar if base is not None else None
    if "lidar" in data:
        table = {key: value for key, value in data["lidar"].items() if key != "type"}
        lidar = kwargs["lidar"] = lidar_from_table(table, f"{prefix}lidar")
    if "rangefinder" in data:
        table = dict(data["rangefinder"])
        if lidar is not None and "beam_angles" not in table:
            unknown = sorted(set(table) - {"noise", "type"})
            if unknown:
                raise ValueError(f"{prefix}rangefinder.{unknown[0]} comes from the lidar; only noise may be set")
            rangefinder = lidar.rangefinder(from_dict(table["noise"], None, f"{prefix}rangefinder.noise"))
            kwargs["rangefinder"] = rangefinder if "noise" in table else lidar.rangefinder()
        else:
            kwargs["rangefinder"] = from_dict(table, Rangefinder, f"{prefix}rangefinder")
    elif lidar is not None and "lidar" in data:
        kwargs["rangefinder"] = lidar.rangefinder()
    if lidar is not None and "lidar" in data and "controller" not in data:
        # The assignment's drive on the new beams; a given controller is kept as written.
        kwargs["controller"] = braitenberg_for(lidar)
    if "measurement" in data:
        kwargs["measurement"] = measurement_from_table(data["measurement"], f"{prefix}measurement")
    if "motion" in data:
        kwargs["motion"] = motion_from_table(data["motion"], f"{prefix}motion")
    return kwargs


def scenario_from_dict(
    data: Mapping[str, Any], where: str = "scenario", base_dir: str | os.PathLike | None = None
) -> Scenario:
    """Build a scenario from the tables of a scenario file (see :meth:`Scenario.to_dict`).

    ``base = "<built-in>"`` starts from a built-in and overrides only the keys given.
    The ``model.rangefinder`` and ``model.odometry`` tables (what the estimators
    assume) override the true rangefinder's and odometry's fields, so
    ``[model.rangefinder] noise = {...}`` changes the assumed noise only.
    Relative map and scene paths start at ``base_dir`` (the scenario file's
    folder; default the working directory).

    Raises
    ------
    ValueError
        A key not allowed, a wrong type or value; the message names the key
        (``scenario.start.kind``), the value and what is allowed.
    """
    data = {LEGACY_KEYS.get(key, key): value for key, value in data.items()}
    check_document(data, where)
    prefix = f"{where}."
    base = SCENARIOS[data["base"]] if "base" in data else None
    kwargs: dict[str, Any] = {
        key: data[key] for key in ("name", "description", "ray_caster", "integrator", "recordings_from") if key in data
    }
    kwargs.update({key: float(data[key]) for key in ("duration", "dt") if key in data})
    if "odometry" in data:
        kwargs["odometry_noise"] = from_dict(dict(data["odometry"]), OdometryNoise, f"{prefix}odometry")
    kwargs.update(_world_kwargs(data, prefix, None if base_dir is None else Path(base_dir), base))
    if "controller" in data:
        params = {key: value for key, value in data["controller"].items() if key != "type"}
        kwargs["controller"] = CONTROLLERS[data["controller"]["type"]](**_plain(params))
    if "start" in data:
        kwargs["start"] = StartDistribution(**_plain(data["start"]))
    if "prior" in data:
        kwargs["prior_spec"] = PriorSpec(**_plain(data["prior"]))
    # Fields the model does not give are the truth's: a model usually differs in its noise only.
    truth = Scenario("truth") if base is None else base
    for key, table in data.get("model", {}).items():
        if key == "map":
            continue
        field_name = "rangefinder" if key == "rangefinder" else "odometry_noise"
        true_value = kwargs.get(field_name, getattr(truth, field_name))
        merged = {**to_dict(true_value), **table}
        kwargs[f"assumed_{key}"] = from_dict(merged, _MODEL_TABLES[key], f"{prefix}model.{key}")
    motion = kwargs.get("motion")
    noise = None if motion is None else motion.odometry_noise(kwargs.get("odometry_noise", truth.odometry_noise))
    if noise is not None:
        if "odometry" in data.get("model", {}):
            raise ValueError(
                f"{prefix}motion and {prefix}model.odometry both give the assumed odometry noise; give one"
            )
        kwargs["assumed_odometry"] = noise
    if "readings" in data:
        readings = _require_table(data["readings"], f"{prefix}readings")
        if set(readings) != {"noise"}:
            raise ValueError(
                f"{prefix}readings must hold exactly one key, noise (a range-noise table), got {sorted(readings)}"
            )
        kwargs["readings_noise"] = from_dict(dict(readings["noise"]), None, f"{prefix}readings.noise")
    if "kidnap" in data:
        kwargs["kidnap_time"] = float(data["kidnap"]["time"])
        kwargs["kidnap_pose"] = tuple(data["kidnap"]["pose"]) if "pose" in data["kidnap"] else None
    try:
        return Scenario(**kwargs) if base is None else dataclasses.replace(base, **kwargs)
    except ValueError as error:
        message = str(error)
        raise ValueError(message if message.startswith(where) else f"{where}: {message}") from None


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Read a scenario file (TOML, UTF-8, at most :data:`MAX_FILE_BYTES`).

    Raises
    ------
    ValueError
        One line naming the file, then the key and the value (or what is wrong
        with the file: missing, too large, not UTF-8, not TOML, nested too deeply).
    """
    path = Path(path)
    where = f"scenario file {str(path)!r}"
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ValueError(f"{where} is {size} bytes, more than the {MAX_FILE_BYTES} a scenario file may have")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ValueError(f"{where} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"{where} is a directory, not a file") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(
            f"{where} is not UTF-8 text: byte {raw[error.start]:#04x} at position {error.start} cannot be decoded"
        ) from None
    try:
        data: Mapping[str, Any] = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{where} is not valid TOML: {error}") from None
    except RecursionError:
        raise ValueError(f"{where} nests arrays or tables too deeply to be a scenario") from None
    if set(data) == {"scenario"} and isinstance(data["scenario"], Mapping):
        data = data["scenario"]
    try:
        if "log" in data:  # a recorded log replayed instead of a simulation
            from filter_zoo.comparisons.scenarios.logs import log_scenario_from_dict

            return log_scenario_from_dict(data, path.parent)
        return scenario_from_dict(data, base_dir=base_directory(path))
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def get_scenario(name: str | os.PathLike) -> Scenario:
    """A built-in scenario by name, or a scenario file (a path ending in ``.toml``).

    Raises
    ------
    ValueError
        Unknown name; the message lists the built-ins.
    """
    text = os.fspath(name)
    if text in SCENARIOS:
        return SCENARIOS[text]
    if text.endswith(".toml") or Path(text).is_file():
        return load_scenario(text)
    raise ValueError(f"unknown scenario {text!r}; built-ins: {', '.join(SCENARIOS)} (or a path to a .toml file)")
