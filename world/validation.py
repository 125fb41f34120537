"""Argument checks shared by every layer: each error names the field and its value.

Every message that echoes a user's value goes through :func:`quoted`, so a
huge value (a YAML alias expanded a million times, a 20,000-vertex list) gives
a short line, not megabytes of text.

Documented physical ranges, checked by the world's constructors (arena,
cylinders, polygon maps, grids, scene slices) so that nothing downstream meets
a magnitude its floating point cannot carry:

* :data:`MAX_COORDINATE`: every map coordinate (centres, corners, vertices,
  origins, bounds) within +-1e6 m, where float64 still resolves 1.2e-10 m
  (at 1e15 m a position is quantised to 0.125 m);
* :data:`MAX_EXTENT`: every length (half sizes, radii) at most 1e6 m;
* :data:`MIN_RESOLUTION`, :data:`MAX_RESOLUTION`: grid cells of 0.1 mm to 100 m.
"""

from __future__ import annotations

import re
import reprlib
from typing import Any

import numpy as np

#: Largest absolute map coordinate (m).
MAX_COORDINATE = 1e6
#: Largest map length (m): an arena's half size, a radius.
MAX_EXTENT = 1e6
#: Smallest and largest grid cell side (m).
MIN_RESOLUTION = 1e-4
MAX_RESOLUTION = 100.0
#: Longest quoted value in a message (characters).
QUOTE_LIMIT = 80

_REPR = reprlib.Repr()
# Bounded work as well as bounded text: reprlib stops descending after a few levels and items.
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = _REPR.maxarray = 8
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = QUOTE_LIMIT


def shorten(text: str, limit: int = QUOTE_LIMIT) -> str:
    """``text`` cut to at most ``limit`` characters, ending in ``...`` when cut."""
    return text if len(text) <= limit else text[: max(limit - 3, 0)] + "..."


def quoted(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """A short ``repr`` of a user's value for a message (at most ``limit`` characters, bounded work)."""
    if isinstance(value, np.ndarray):
        text = np.array2string(value, threshold=8, edgeitems=3, separator=", ")
    else:
        text = _REPR.repr(value)
    return shorten(text, limit)


def require_finite(name: str, value: Any) -> None:
    """Raise ``ValueError`` unless every element of ``value`` is a finite number."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be numeric, got {quoted(value)}") from None
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {quoted(value)}")


def require_positive(name: str, value: Any) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number strictly above zero."""
    require_finite(name, value)
    if not np.all(np.asarray(value, dtype=float) > 0):
        raise ValueError(f"{name} must be > 0, got {quoted(value)}")


def require_non_negative(name: str, value: Any) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number at or above zero."""
    require_finite(name, value)
    if not np.all(np.asarray(value, dtype=float) >= 0):
        raise ValueError(f"{name} must be >= 0, got {quoted(value)}")


def require_probability(name: str, value: Any) -> None:
    """Raise ``ValueError`` unless ``value`` lies in [0, 1]."""
    require_finite(name, value)
    if not np.all((np.asarray(value, dtype=float) >= 0) & (np.asarray(value, dtype=float) <= 1)):
        raise ValueError(f"{name} must be in [0, 1], got {quoted(value)}")


def require_in_range(name: str, value: Any, low: float, high: float, unit: str = "m") -> None:
    """Raise ``ValueError`` unless every element of ``value`` is finite and in ``[low, high]``.

    The message names the documented range, so a user sees which limit a value broke.
    """
    require_finite(name, value)
    array = np.asarray(value, dtype=float)
    if not np.all((array >= low) & (array <= high)):
        raise ValueError(f"{name} must be in [{low:g}, {high:g}] {unit}, got {quoted(value)}")


def require_coordinate(name: str, value: Any) -> None:
    """Raise ``ValueError`` unless every element is a finite coordinate within +-:data:`MAX_COORDINATE` m."""
    require_in_range(name, value, -MAX_COORDINATE, MAX_COORDINATE)


def require_extent(name: str, value: Any) -> None:
    """Raise ``ValueError`` unless every element is a length in (0, :data:`MAX_EXTENT`] m."""
    require_positive(name, value)
    require_in_range(name, value, 0.0, MAX_EXTENT)


def require_resolution(name: str, value: Any) -> None:
    """Raise ``ValueError`` unless ``value`` is a cell side in [:data:`MIN_RESOLUTION`, :data:`MAX_RESOLUTION`] m."""
    require_positive(name, value)
    require_in_range(name, value, MIN_RESOLUTION, MAX_RESOLUTION)


def require_tag(name: str, value: Any) -> None:
    """Raise ``ValueError`` unless ``value`` is a name as files write it: lower-case letters, digits and '-'."""
    if not isinstance(value, str) or not re.fullmatch(r"[a-z0-9][a-z0-9\-]*", value):
        raise ValueError(f"{name} must be lower-case letters, digits and '-', got {value!r}")


def require_generator(name: str, value: Any) -> None:
    """Raise ``ValueError`` unless ``value`` is a ``numpy.random.Generator``."""
    if not isinstance(value, np.random.Generator):
        raise ValueError(
            f"{name} must be a numpy.random.Generator (use numpy.random.default_rng(seed)), got {type(value).__name__}"
        )
