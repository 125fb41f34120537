"""Occupancy grids: the map ROS users bring (map_server format, see :mod:`filter_zoo.world.maps.map_server`).

Cells follow ``nav_msgs/OccupancyGrid``: row 0 is the lowest ``y``, column 0
the lowest ``x``, and cell ``(row j, column i)`` covers
``[x0 + i r, x0 + (i + 1) r) x [y0 + j r, y0 + (j + 1) r)`` for the origin
``(x0, y0)`` (the lower-left corner of the lower-left cell) and resolution
``r``. Values are :data:`FREE` (0), :data:`OCCUPIED` (100) or :data:`UNKNOWN` (-1).

As in amcl, rays stop at occupied *and* unknown cells, the likelihood field
measures the distance to occupied cells only, and poses are drawn from free
cells only. A pose is valid when its cell is free and the robot's disc clears
every non-free cell: the distance from the cell's centre to the nearest
non-free cell's centre, less half a cell, is at least the robot radius (so
validity, like everything here, is resolved to one cell). Outside the grid
counts as unknown for validity and as empty for rays (which read ``inf``).

Documented limits: at most :data:`MAX_GRID_CELLS` cells (for a walled 4000 x
4000 grid, ``OccupancyGrid(cells, 0.05)`` then its ``safe_field`` and
``obstacle_distance()`` took a process from 173 to a peak of 830 MiB
resident), a resolution in [1e-4, 100] m and every corner within the map
coordinate range (:mod:`filter_zoo.world.validation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from filter_zoo.world.maps.gridcast import cast_grid, safe_distance_field
from filter_zoo.world.validation import (
    quoted,
    require_coordinate,
    require_finite,
    require_generator,
    require_positive,
    require_resolution,
)

FREE = 0
OCCUPIED = 100
UNKNOWN = -1
#: Most cells a grid may have: 4000 x 4000, a 200 m square at 5 cm (map images, decoded grids, scene slices).
MAX_GRID_CELLS = 16_000_000


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """An occupancy grid map.

    Parameters
    ----------
    cells : array_like of int, shape (H, W)
        :data:`FREE`, :data:`OCCUPIED` or :data:`UNKNOWN` per cell; row 0 at the lowest ``y``.
    resolution : float
        Cell side (m), > 0.
    origin : tuple of float
        ``(x0, y0)``: world position of the lower-left corner of cell (0, 0) (m).
    robot_radius : float
        Radius of the robot's disc (m), >= 0.

    Raises
    ------
    ValueError
        Naming the field and its value: a resolution outside [1e-4, 100] m,
        an origin or far corner outside the coordinate range, more than
        :data:`MAX_GRID_CELLS` cells, a cell value other than 0, 100 or -1,
        or no valid free cell.
    """

    cells: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    robot_radius: float = 0.0525

    def __post_init__(self) -> None:
        require_resolution("grid.resolution", self.resolution)
        if np.shape(self.origin) != (2,):
            raise ValueError(f"grid.origin must be (x, y), got {quoted(self.origin)}")
        require_coordinate("grid.origin", self.origin)
        require_finite("grid.robot_radius", self.robot_radius)
        if self.robot_radius < 0:
            raise ValueError(f"grid.robot_radius must be >= 0, got {self.robot_radius!r}")
        cells = np.asarray(self.cells)
        if cells.ndim != 2 or min(cells.shape) < 1:
            raise ValueError(f"grid.cells must be a non-empty 2-D array, got shape {cells.shape}")
        if cells.size > MAX_GRID_CELLS:
            raise ValueError(
                f"grid.cells has {cells.shape[0]} x {cells.shape[1]} cells, more than MAX_GRID_CELLS={MAX_GRID_CELLS}"
            )
        far = (
            float(self.origin[0]) + cells.shape[1] * float(self.resolution),
            float(self.origin[1]) + cells.shape[0] * float(self.resolution),
        )
        require_coordinate("grid's far corner (origin + shape x resolution)", far)
        bad = ~np.isin(cells, (FREE, OCCUPIED, UNKNOWN))
        if bad.any():
            j, i = np.argwhere(bad)[0]
            raise ValueError(f"grid.cells must hold 0, 100 or -1, got {cells[j, i]!r} at row {j}, column {i}")
        cells = cells.astype(np.int8)
        cells.setflags(write=False)
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "robot_radius", float(self.robot_radius))
        if not self.valid_cells.any():
            raise ValueError(
                f"grid has no free space: no free cell clears a robot of radius {self.robot_radius} "
                f"({int((cells == FREE).sum())} free cells of {cells.size})"
            )

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``: rows and columns."""
        return self.cells.shape

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid (m)."""
        height, width = self.shape
        x0, y0 = self.origin
        return x0, x0 + width * self.resolution, y0, y0 + height * self.resolution

    @cached_property
    def blocking(self) -> np.ndarray:
        """Cells that stop rays (occupied or unknown), bool (H, W)."""
        return self.cells != FREE

    @cached_property
    def valid_cells(self) -> np.ndarray:
        """Cells where the robot's centre may be (see the module docstring), bool (H, W)."""
        # A one-cell non-free border stands for the unknown outside of the grid.
        padded = np.pad(self.blocking, 1, constant_values=True)
        centres = ndimage.distance_transform_edt(~padded)[1:-1, 1:-1] * self.resolution
        return (self.cells == FREE) & (centres - 0.5 * self.resolution >= self.robot_radius)

    @cached_property
    def safe_field(self) -> np.ndarray:
        """The grid caster's field (:func:`~filter_zoo.world.maps.gridcast.safe_distance_field`)."""
        return safe_distance_field(self.blocking)

    def obstacle_distance(self, max_distance: float = math.inf) -> np.ndarray:
        """Distance (m) from each cell's centre to the nearest occupied cell's centre, capped at ``max_distance``.

        amcl's ``occ_dist``, from ``scipy.ndimage.distance_transform_edt``.
        A grid without occupied cells is ``max_distance`` everywhere.

        Returns
        -------
        numpy.ndarray of float, shape (H, W)
        """
        occupied = self.cells == OCCUPIED
        if not occupied.any():
            return np.full(self.shape, float(max_distance))
        return np.minimum(ndimage.distance_transform_edt(~occupied) * self.resolution, max_distance)

    def cell_index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row, column and inside-the-grid mask of each point (..., 2 or 3); outside rows/columns are clipped."""
        points = np.asarray(points, dtype=float)
        x0, y0 = self.origin
        with np.errstate(invalid="ignore"):
            column = np.floor((points[..., 0] - x0) / self.resolution)
            row = np.floor((points[..., 1] - y0) / self.resolution)
            inside = (column >= 0) & (column < self.shape[1]) & (row >= 0) & (row < self.shape[0])
        row = np.where(inside, row, 0).astype(np.intp)
        column = np.where(inside, column, 0).astype(np.intp)
        return row, column, inside

    def cell_centres(self, rows: np.ndarray, columns: np.ndarray) -> np.ndarray:
        """World ``(x, y)`` of cell centres, shape (..., 2)."""
        x0, y0 = self.origin
        return np.stack(
            ((np.asarray(columns) + 0.5) * self.resolution + x0, (np.asarray(rows) + 0.5) * self.resolution + y0),
            axis=-1,
        )

    # ------------------------------------------------------------------ the Map protocol
    def is_valid(self, poses: np.ndarray) -> np.ndarray:
        """Whether the robot's centre may be at each pose (shape (..., 2) or (..., 3) -> (...)); False off the grid."""
        row, column, inside = self.cell_index(poses)
        return inside & self.valid_cells[row, column]

    def valid_area(self) -> float:
        """Area (m^2) of the valid cells."""
        return float(self.valid_cells.sum()) * self.resolution**2

    def sample_valid(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` poses uniform over the valid cells, headings uniform on [-pi, pi), shape (n, 3)."""
        require_generator("rng", rng)
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        rows, columns = np.nonzero(self.valid_cells)
        pick = rng.integers(rows.size, size=n)
        corner = self.cell_centres(rows[pick], columns[pick]) - 0.5 * self.resolution
        xy = corner + self.resolution * rng.uniform(size=(n, 2))
        return np.column_stack((xy, rng.uniform(-math.pi, math.pi, n)))

    def uniform_moments(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean (3,) and covariance (3, 3) of the uniform distribution over valid poses.

        Exact for the union of valid cells (cell centres plus the within-cell
        variance ``r^2 / 12``); heading as :meth:`Arena.uniform_moments`.
        """
        rows, columns = np.nonzero(self.valid_cells)
        centres = self.cell_centres(rows, columns)
        cov = np.zeros((3, 3))
        cov[:2, :2] = np.cov(centres.T, bias=True) + np.eye(2) * self.resolution**2 / 12
        cov[2, 2] = math.pi**2 / 3
        return np.array([*centres.mean(axis=0), 0.0]), cov

    def cast(self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float) -> np.ndarray:
        """Ranges from each pose along each beam to the first occupied or unknown cell's boundary.

        Parameters
        ----------
        poses : array_like, shape (N, 3) or (3,)
        beam_angles : array_like, shape (B,)
            Relative to the heading (rad).
        max_range : float
            Hits beyond it, and rays that leave the grid, read ``inf``.

        Returns
        -------
        numpy.ndarray, shape (N, B) (or (B,) for one pose)
        """
        require_positive("max_range", max_range)
        single = np.ndim(poses) == 1
        ranges = cast_grid(poses, beam_angles, self.safe_field, self.origin, self.resolution, max_range)
        return ranges[0] if single else ranges

    def __repr__(self) -> str:
        height, width = self.shape
        return (
            f"OccupancyGrid({height} x {width} cells at {self.resolution} m, origin={self.origin}, "
            f"robot_radius={self.robot_radius})"
        )
