"""The ``[map]``, ``[lidar]`` and ``[measurement]`` tables of a scenario file: your own world.

``[map]`` names the world in one of four ways (paths relative to the scenario file)::

    [map]
    file = "office.yaml"          # a ROS map_server YAML (PGM/PNG image) or a polygon-map .toml
    # builtin = "office"          # the generated office grid
    # [map.polygon]               # a polygon map written inline (see filter_zoo.world.maps.polygon)
    # boundary = [[-3, -2], [3, -2], [3, 2], [-3, 2]]

    [map]                         # a PyBullet scene as the true world
    scene = "samurai.urdf"        # a URDF/SDF path or a pybullet_data name
    resolution = 0.1              # the estimators' grid: the scene sliced at the sensor height ...
    bounds = [-15, 15, -14, 14]   # ... over this region (default: the scene's extent)
    free_seed = [0, 0]            # ... keeping only the free space reachable from here
    # file = "my-map.yaml"        # ... or this map file instead of the slice

plus ``robot_radius`` (m) for every form. ``[lidar]`` is a preset
(``preset = "lds-360"``, optionally with ``max_beams``) or a
``sensor_msgs/LaserScan`` description (``angle_min``, ``angle_max``,
``angle_increment``, ``range_min``, ``range_max``, ``max_beams``; ROS 1's
``laser_max_beams`` is the same key). ``[measurement]`` is ``model = "beam"``
or ``"likelihood-field"`` with amcl's parameter names (``z_hit``, ``z_rand``,
``z_max``, ``sigma_hit``, ``laser_likelihood_max_dist``; ROS 1's ``laser_z_hit``
... are the same keys) and ``interpolation``.

Every error is one line naming the key and the value, or the map or scene
file and its problem; nothing is written.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from filter_zoo.comparisons.scenarios.sensors import LIKELIHOOD_PARAMETERS, MEASUREMENT_KINDS, MeasurementSpec
from filter_zoo.world.maps import PolygonMap, office_grid, read_map_server
from filter_zoo.world.maps.protocol import Map
from filter_zoo.world.scenes.scene_map import SceneMap
from filter_zoo.world.sensors.lidar import Lidar, lidar_by_name
from filter_zoo.world.validation import quoted

#: The keys of a ``[map]`` table.
MAP_KEYS = ("file", "builtin", "polygon", "scene", "resolution", "bounds", "free_seed", "robot_radius")
#: Maps ``builtin`` may name.
BUILTIN_MAPS = {"office": office_grid}
_DEFAULT_RADIUS = 0.0525


def _finite_numbers(where: str, key: str, value: Any, count: int) -> tuple[float, ...]:
    if (
        not isinstance(value, list)
        or len(value) != count
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        raise ValueError(f"{where}.{key} must be {count} finite numbers, got {quoted(value)}")
    return tuple(float(v) for v in value)


def _positive(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{where}.{key} must be a finite number > 0, got {quoted(value)}")
    return float(value)


def _resolve(base_dir: Path | None, name: Any, where: str) -> Path:
    if not isinstance(name, str) or not name:
        raise ValueError(f"{where} must be a file name, got {quoted(name)}")
    path = Path(name)
    return path if path.is_absolute() or base_dir is None else base_dir / path


def read_map_file(path: Path, robot_radius: float | None = None) -> Map:
    """A map_server YAML (``.yaml`` / ``.yml``) or a polygon-map TOML (``.toml``) file.

    ``robot_radius`` overrides the file's (a polygon map's) or the default 0.0525 m.

    Raises
    ------
    ValueError
        Naming the file: another suffix, or whatever the reader finds wrong with it.
    """
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return read_map_server(path, _DEFAULT_RADIUS if robot_radius is None else robot_radius)
    if suffix == ".toml":
        map_ = PolygonMap.from_toml(path)
        return map_ if robot_radius is None else dataclasses.replace(map_, robot_radius=robot_radius)
    raise ValueError(f"{path}: a map file must be map_server YAML (.yaml) or a polygon map (.toml), got {suffix!r}")


def map_from_table(table: Any, where: str, base_dir: Path | None) -> tuple[Map, Map | None]:
    """``(true world, estimators' map or None)`` from a ``[map]`` table (see the module docstring)."""
    if not isinstance(table, Mapping):
        raise ValueError(f"{where} must be a table, got {quoted(table)}")
    unknown = sorted(set(table) - set(MAP_KEYS))
    if unknown:
        raise ValueError(f"{where}.{unknown[0]} is not allowed; allowed keys: {list(MAP_KEYS)}")
    radius: float | None = None
    if "robot_radius" in table:
        value = table["robot_radius"]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{where}.robot_radius must be a finite number >= 0, got {quoted(value)}")
        radius = float(value)
    sources = [key for key in ("builtin", "polygon", "scene") if key in table]
    if "file" in table and "scene" not in table:
        sources.append("file")
    if len(sources) != 1:
        raise ValueError(f"{where} must name exactly one of file, builtin, polygon or scene; got {sources or 'none'}")
    if "scene" not in table:
        extra = sorted({"resolution", "bounds", "free_seed"} & set(table))
        if extra:
            raise ValueError(f"{where}.{extra[0]} is only for a scene")
    (source,) = sources
    if source == "builtin":
        name = table["builtin"]
        if name not in BUILTIN_MAPS:
            raise ValueError(f"{where}.builtin must be one of {sorted(BUILTIN_MAPS)}, got {quoted(name)}")
        return BUILTIN_MAPS[name](_DEFAULT_RADIUS if radius is None else radius), None
    if source == "polygon":
        polygon = dict(table["polygon"]) if isinstance(table["polygon"], Mapping) else table["polygon"]
        if isinstance(polygon, dict) and radius is not None:
            polygon["robot_radius"] = radius
        return PolygonMap.from_mapping(polygon, source=f"{where}.polygon"), None
    if source == "file":
        return read_map_file(_resolve(base_dir, table["file"], f"{where}.file"), radius), None
    return _scene_map(table, where, base_dir, radius)


def _scene_map(
    table: Mapping[str, Any], where: str, base_dir: Path | None, robot_radius: float | None
) -> tuple[Map, Map | None]:
    from filter_zoo.world.scenes.slicing import FileScene, check_slice, grid_from_scene

    name = table["scene"]
    if not isinstance(name, str) or not name:
        raise ValueError(f"{where}.scene must be a URDF/SDF path or a pybullet_data name, got {quoted(name)}")
    if "resolution" not in table:
        raise ValueError(f"{where}.resolution is missing: the cell side (m) of the scene's slice")
    resolution = _positive(where, "resolution", table["resolution"])
    bounds: Any = _finite_numbers(where, "bounds", table["bounds"], 4) if "bounds" in table else None
    seed: Any = _finite_numbers(where, "free_seed", table["free_seed"], 2) if "free_seed" in table else None
    radius = _DEFAULT_RADIUS if robot_radius is None else robot_radius
    local = _resolve(base_dir, name, f"{where}.scene")
    scene_path = str(local) if local.is_file() else name
    assumed = None
    if "file" in table:
        assumed = read_map_file(_resolve(base_dir, table["file"], f"{where}.file"), radius)
    try:
        check_slice(resolution, bounds)  # what needs no scene is refused before loading it
    except ValueError as error:
        raise ValueError(f"{where}: scene {name!r}: {error}") from None
    with FileScene(scene_path, robot_radius=radius) as scene:
        try:
            grid = grid_from_scene(scene, resolution, bounds=bounds, free_seed=seed, robot_radius=radius)
        except ValueError as error:
            raise ValueError(f"{where}: scene {name!r}: {error}") from None
    return SceneMap(scene_path, grid), assumed


def lidar_from_table(table: Any, where: str) -> Lidar:
    """A :class:`Lidar` from a ``[lidar]`` table: ``preset`` (+ ``max_beams``) or LaserScan fields."""
    if not isinstance(table, Mapping):
        raise ValueError(f"{where} must be a table, got {quoted(table)}")
    table = _ros1_spellings(table, where, {"laser_max_beams": "max_beams"})
    try:
        if "preset" in table:
            lidar = lidar_by_name(table.pop("preset"))
            unknown = sorted(set(table) - {"max_beams"})
            if unknown:
                raise ValueError(f"{unknown[0]} cannot be set with a preset (only max_beams can)")
            if "max_beams" in table:
                lidar = Lidar(**{**_lidar_fields(lidar), "max_beams": table["max_beams"]})
            return lidar
        if "order" in table and isinstance(table["order"], list):
            table["order"] = tuple(table["order"])
        return Lidar.from_mapping(table, source="lidar")
    except (TypeError, ValueError) as error:
        message = str(error).removeprefix("lidar.").removeprefix("lidar ")
        raise ValueError(f"{where}.{message}") from None


def _lidar_fields(lidar: Lidar) -> dict[str, Any]:
    return {name: getattr(lidar, name) for name in Lidar.__dataclass_fields__}


def _ros1_spellings(table: Mapping[str, Any], where: str, spellings: Mapping[str, str]) -> dict[str, Any]:
    """``table`` with ROS 1 amcl's ``laser_`` names read as nav2's (the names used here); both: an error."""
    out = dict(table)
    for ros1, name in spellings.items():
        if ros1 in out:
            if name in out:
                raise ValueError(f"{where}.{ros1} and {where}.{name} are the same parameter; give one")
            out[name] = out.pop(ros1)
    return out


def measurement_from_table(table: Any, where: str) -> MeasurementSpec:
    """A :class:`MeasurementSpec` from a ``[measurement]`` table (``model`` plus amcl's parameters)."""
    if not isinstance(table, Mapping):
        raise ValueError(f"{where} must be a table, got {quoted(table)}")
    table = _ros1_spellings(table, where, {f"laser_{name}": name for name in ("z_hit", "z_rand", "z_max", "sigma_hit")})
    kind = table.pop("model", "beam")
    if kind not in MEASUREMENT_KINDS:
        raise ValueError(f"{where}.model must be one of {list(MEASUREMENT_KINDS)}, got {quoted(kind)}")
    for key in table:
        if key not in LIKELIHOOD_PARAMETERS:
            raise ValueError(f"{where}.{key} is not allowed; allowed keys: {['model', *LIKELIHOOD_PARAMETERS]}")
    try:
        return MeasurementSpec(kind, tuple(table.items()))
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


def base_directory(path: str | os.PathLike | None) -> Path | None:
    """The folder a scenario file's relative map paths start from."""
    return None if path is None else Path(path).resolve().parent
