"""The shipped example grid: a small office drawn from code (no binary file in the repository).

20 m x 20 m at 5 cm (400 x 400 cells), origin (-10, -10): a corridor across
the middle, four rooms north of it and three south, each with a 0.9 m door
onto the corridor, desks and a round pillar. Every wall is 10 cm (two cells)
thick, the outer walls 15 cm; everything else is free.
"""

from __future__ import annotations

import numpy as np

from filter_zoo.world.maps.grid import FREE, OCCUPIED, OccupancyGrid

#: The office's cell side (m), size in cells and origin (m).
OFFICE_RESOLUTION = 0.05
OFFICE_CELLS = 400
OFFICE_ORIGIN = (-10.0, -10.0)

# Rectangles (x_min, x_max, y_min, y_max) in metres from the grid's lower-left corner.
_WALL = 0.10
_OUTER = 0.15
_CORRIDOR = (9.0, 11.0)
_NORTH_SPLITS = (5.0, 10.0, 15.0)
_SOUTH_SPLITS = (6.5, 13.5)
_DOOR = 0.9
_FURNITURE = (
    (1.5, 3.5, 15.0, 15.8),  # desks
    (6.5, 8.5, 17.0, 17.8),
    (11.5, 12.3, 13.0, 15.0),
    (16.5, 18.5, 15.5, 16.3),
    (2.0, 4.5, 3.0, 4.0),  # meeting table
    (8.0, 12.0, 1.0, 1.6),  # shelves
    (15.5, 16.3, 4.0, 6.5),
)
_PILLAR = (10.0, 5.0, 0.4)  # centre x, centre y, radius


def office_cells() -> np.ndarray:
    """The office's cells (400, 400), row 0 at the lowest ``y``."""
    size = OFFICE_CELLS * OFFICE_RESOLUTION
    cells = np.full((OFFICE_CELLS, OFFICE_CELLS), FREE, dtype=np.int8)
    centres = (np.arange(OFFICE_CELLS) + 0.5) * OFFICE_RESOLUTION
    y, x = np.meshgrid(centres, centres, indexing="ij")

    def fill(x_min: float, x_max: float, y_min: float, y_max: float) -> None:
        cells[(x > x_min) & (x < x_max) & (y > y_min) & (y < y_max)] = OCCUPIED

    def clear(x_min: float, x_max: float, y_min: float, y_max: float) -> None:
        cells[(x > x_min) & (x < x_max) & (y > y_min) & (y < y_max)] = FREE

    fill(0, size, 0, _OUTER)
    fill(0, size, size - _OUTER, size)
    fill(0, _OUTER, 0, size)
    fill(size - _OUTER, size, 0, size)
    south, north = _CORRIDOR
    fill(0, size, south - _WALL, south)
    fill(0, size, north, north + _WALL)
    for split in _NORTH_SPLITS:
        fill(split - _WALL / 2, split + _WALL / 2, north, size)
    for split in _SOUTH_SPLITS:
        fill(split - _WALL / 2, split + _WALL / 2, 0, south)
    # One door per room, 1 m from the room's west wall.
    for west in (0.0, *_NORTH_SPLITS):
        clear(west + 1.0, west + 1.0 + _DOOR, north - 0.01, north + _WALL + 0.01)
    for west in (0.0, *_SOUTH_SPLITS):
        clear(west + 1.0, west + 1.0 + _DOOR, south - _WALL - 0.01, south + 0.01)
    for rectangle in _FURNITURE:
        fill(*rectangle)
    px, py, radius = _PILLAR
    cells[(x - px) ** 2 + (y - py) ** 2 < radius**2] = OCCUPIED
    return cells


def office_grid(robot_radius: float = 0.0525) -> OccupancyGrid:
    """The office as an :class:`OccupancyGrid` (see the module docstring)."""
    return OccupancyGrid(office_cells(), OFFICE_RESOLUTION, OFFICE_ORIGIN, robot_radius)
