"""What every map offers the simulator and the estimators.

:class:`Map` is structural (``typing.Protocol``): the assignment's
:class:`~filter_zoo.world.maps.arena.Arena` satisfies it unchanged, as do
:class:`~filter_zoo.world.maps.polygon.PolygonMap` and
:class:`~filter_zoo.world.maps.grid.OccupancyGrid`. Maps whose ranges are
differentiable in closed form also offer ``cast_jacobian`` (see
:class:`DifferentiableMap`).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Map(Protocol):
    """Free space and ray casting of a 2-D world.

    ``bounds`` is ``(x_min, x_max, y_min, y_max)`` enclosing the free space;
    ``robot_radius`` the radius of the robot's disc that validity keeps clear.
    """

    @property
    def robot_radius(self) -> float:
        """The robot's radius (m): a centre closer to an obstacle than this is invalid."""

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the map (m)."""

    def is_valid(self, poses: np.ndarray) -> np.ndarray:
        """Poses (..., 2) or (..., 3) -> bool (...): may the robot's centre be there."""
        ...

    def sample_valid(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` poses (n, 3) uniform over the valid region, headings uniform."""
        ...

    def valid_area(self) -> float:
        """Area of the valid region (m^2)."""
        ...

    def uniform_moments(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean (3,) and covariance (3, 3) of the uniform distribution over valid poses."""
        ...

    def cast(self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float) -> np.ndarray:
        """Ranges (N, B) from poses (N, 3) along beams (B,) relative to the heading; ``inf`` for no return."""
        ...


@runtime_checkable
class DifferentiableMap(Map, Protocol):
    """A map that also gives exact range derivatives."""

    def cast_jacobian(
        self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ranges (N, B), ``d range / d (x, y, theta)`` (N, B, 3) and the surface hit (N, B)."""
        ...


def require_map(name: str, value: object) -> None:
    """Raise ``ValueError`` unless ``value`` satisfies :class:`Map`."""
    if not isinstance(value, Map):
        raise ValueError(
            f"{name} must be a map (bounds, robot_radius, is_valid, sample_valid, valid_area, "
            f"uniform_moments, cast), got {type(value).__name__}"
        )
