"""Plain-data round trips for the world's configuration objects.

Recordings store their arena, rangefinder and noise models as JSON, and
scenario files describe them in TOML; both go through :func:`to_dict` and
:func:`from_dict`, so there is one definition of what each object's fields are.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from filter_zoo.world.arena import Arena, Cylinder
from filter_zoo.world.noise import BeamMixtureNoise, GaussianRangeNoise, OdometryNoise, StudentTRangeNoise
from filter_zoo.world.rangefinder import Rangefinder

#: The ``type`` tag of each configuration class, as written in files.
CONFIG_TYPES: dict[str, type] = {
    "arena": Arena,
    "cylinder": Cylinder,
    "rangefinder": Rangefinder,
    "gaussian": GaussianRangeNoise,
    "student-t": StudentTRangeNoise,
    "beam-mixture": BeamMixtureNoise,
    "odometry": OdometryNoise,
}
_TAGS = {cls: tag for tag, cls in CONFIG_TYPES.items()}


def to_dict(obj: Any) -> Any:
    """A JSON/TOML-friendly nested dict with a ``type`` tag for each configuration object."""
    if type(obj) in _TAGS:
        out: dict[str, Any] = {"type": _TAGS[type(obj)]}
        for f in dataclasses.fields(obj):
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
        The class the data must describe.
    where : str
        Dotted location used in error messages (``scenario.truth.noise``).

    Raises
    ------
    ValueError
        Unknown ``type`` or key; the message names the location and the allowed values.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a table, got {data!r}")
    tag = data.get("type")
    if tag is None and expected is not None:
        cls = expected
    elif tag in CONFIG_TYPES:
        cls = CONFIG_TYPES[tag]
    else:
        allowed = sorted(CONFIG_TYPES) if expected is None else [_TAGS.get(expected, expected.__name__)]
        raise ValueError(f"{where}.type = {tag!r} is not one of {allowed}")
    if expected is not None and cls is not expected and not _compatible(cls, expected):
        raise ValueError(f"{where}.type = {tag!r} is not allowed here; expected {_TAGS.get(expected)!r}")
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key == "type":
            continue
        if key not in names:
            raise ValueError(f"{where}.{key} is not a field of {_TAGS[cls]}; allowed: {sorted(names)}")
        if key == "cylinders":
            value = tuple(from_dict(item, Cylinder, f"{where}.cylinders[{i}]") for i, item in enumerate(value))
        elif key == "noise":
            value = from_dict(value, None, f"{where}.noise")
        elif key in ("centre", "beam_angles"):
            value = tuple(value)
        kwargs[key] = value
    return cls(**kwargs)


_NOISE_TYPES = (GaussianRangeNoise, StudentTRangeNoise, BeamMixtureNoise)


def _compatible(cls: type, expected: type) -> bool:
    return expected is None or (cls in _NOISE_TYPES and expected in _NOISE_TYPES)
