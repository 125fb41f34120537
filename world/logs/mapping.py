"""Occupancy grids built from a log's scans at its reference poses (what ``filter-zoo map-from-log`` writes).

Every beam of every scan is traced from the laser's reference pose through the
grid (an exact cell walk, Amanatides and Woo): the cell its reading ends in
gets a **hit**, every cell it crosses before that a **pass** (at most one per
beam). A reading at or beyond ``max_range`` (or a "no return") ends nowhere:
it passes through the cells up to ``clear_no_return`` metres (default 0: a
no-return beam clears nothing) and hits none. Then, per cell:

* **occupied** if it has a hit and ``hits / (hits + passes) >= occupied_share``
  (default 0.25: a wall seen from a quarter of the beams that reached it);
* **free** if it is not occupied and has a pass, or lies within
  ``robot_radius`` of the reference trajectory (the robot was there);
* **unknown** otherwise.

The grid covers the traced cells plus ``margin`` metres, in the reference
poses' frame, so the reference trajectory and the map line up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from filter_zoo.world.maps.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from filter_zoo.world.recording import Recording
from filter_zoo.world.validation import require_non_negative, require_positive

#: Largest grid built (cells): 25 M cells is 250 m x 250 m at 5 cm.
MAX_MAP_CELLS = 25_000_000


@dataclass(frozen=True, eq=False)
class MapCounts:
    """The evidence behind a map: ``hits`` and ``passes`` per cell, int32 (H, W), rows from the lowest ``y``."""

    hits: np.ndarray
    passes: np.ndarray


@numba.njit(cache=True, nogil=True)
def _trace(
    origins: np.ndarray,
    directions: np.ndarray,
    lengths: np.ndarray,
    ends: np.ndarray,
    x0: float,
    y0: float,
    resolution: float,
    hits: np.ndarray,
    passes: np.ndarray,
) -> None:
    """Walk each ray (origin (R, 2), unit direction (R, 2), length (R,)) cell by cell, counting into the grids.

    ``ends[r]`` says whether ray ``r`` ends in a hit. Each ray is a sequential walk; rays are independent.
    """
    height, width = hits.shape
    for r in range(origins.shape[0]):
        ox = (origins[r, 0] - x0) / resolution
        oy = (origins[r, 1] - y0) / resolution
        dx, dy = directions[r, 0], directions[r, 1]
        length = lengths[r] / resolution
        i, j = int(math.floor(ox)), int(math.floor(oy))
        end_i = int(math.floor(ox + dx * length))
        end_j = int(math.floor(oy + dy * length))
        step_i = 1 if dx > 0 else -1
        step_j = 1 if dy > 0 else -1
        next_x = (i + (1 if dx > 0 else 0) - ox) / dx if dx != 0 else math.inf
        next_y = (j + (1 if dy > 0 else 0) - oy) / dy if dy != 0 else math.inf
        delta_x = abs(1.0 / dx) if dx != 0 else math.inf
        delta_y = abs(1.0 / dy) if dy != 0 else math.inf
        travelled = 0.0
        while True:
            if i == end_i and j == end_j:
                break
            if 0 <= i < width and 0 <= j < height:
                passes[j, i] += 1
            if next_x < next_y:
                travelled = next_x
                next_x += delta_x
                i += step_i
            else:
                travelled = next_y
                next_y += delta_y
                j += step_j
            if travelled >= length:
                break
        if ends[r] and 0 <= end_i < width and 0 <= end_j < height:
            hits[end_j, end_i] += 1


def map_from_recording(
    recording: Recording,
    resolution: float,
    *,
    max_range: float = 30.0,
    clear_no_return: float = 0.0,
    occupied_share: float = 0.25,
    margin: float = 1.0,
    robot_radius: float = 0.0525,
) -> tuple[OccupancyGrid, MapCounts]:
    """The occupancy grid of a recording's scans at its true (reference) poses (see the module docstring).

    Parameters
    ----------
    recording : Recording
        With ground truth (``recording.has_truth``); its poses are the laser's.
    resolution : float
        Cell side (m).
    max_range : float
        Readings at or beyond this (m), or beyond the rangefinder's range, are "no return".
    clear_no_return : float
        How far (m) a no-return beam clears.
    occupied_share : float
        The occupancy rule's threshold on ``hits / (hits + passes)``, in (0, 1].
    margin : float
        Border (m) around the traced cells.
    robot_radius : float
        The grid's robot radius; cells within it of the trajectory are free.

    Returns
    -------
    grid : OccupancyGrid
    counts : MapCounts

    Raises
    ------
    ValueError
        Naming the argument: no ground truth, a bad number, or a grid above :data:`MAX_MAP_CELLS` cells.
    """
    if not recording.has_truth:
        raise ValueError("a map from a log needs its reference poses; import it with its truth (--truth)")
    require_positive("resolution", resolution)
    require_positive("max_range", max_range)
    require_non_negative("clear_no_return", clear_no_return)
    require_non_negative("margin", margin)
    require_non_negative("robot_radius", robot_radius)
    if not 0 < occupied_share <= 1:
        raise ValueError(f"occupied_share must be in (0, 1], got {occupied_share!r}")
    poses, ranges = recording.poses, recording.ranges
    angles = recording.rangefinder.angles
    limit = min(max_range, recording.rangefinder.max_range)
    heading = poses[:, 2:3] + angles[None, :]
    ends = np.isfinite(ranges) & (ranges < limit)
    lengths = np.where(ends, ranges, clear_no_return)
    origins = np.repeat(poses[:, :2], len(angles), axis=0)
    directions = np.column_stack([np.cos(heading).ravel(), np.sin(heading).ravel()])
    tips = origins + directions * lengths.reshape(-1, 1)
    low = np.minimum(tips.min(axis=0), poses[:, :2].min(axis=0)) - margin
    high = np.maximum(tips.max(axis=0), poses[:, :2].max(axis=0)) + margin
    # A span of a whole number of cells stays that many cells despite rounding.
    width, height = (int(v) for v in np.ceil((high - low) / resolution - 1e-9))
    if width * height > MAX_MAP_CELLS:
        raise ValueError(
            f"resolution {resolution:g} m gives {height} x {width} cells over {high[0] - low[0]:.0f} m x "
            f"{high[1] - low[1]:.0f} m, more than the {MAX_MAP_CELLS} a map may have"
        )
    hits = np.zeros((height, width), dtype=np.int32)
    passes = np.zeros((height, width), dtype=np.int32)
    _trace(
        origins,
        directions,
        lengths.ravel(),
        ends.ravel(),
        float(low[0]),
        float(low[1]),
        float(resolution),
        hits,
        passes,
    )
    occupied = (hits > 0) & (hits >= occupied_share * (hits + passes))
    cells = np.full((height, width), UNKNOWN, dtype=np.int8)
    cells[(passes > 0) & ~occupied] = FREE
    cells[_near_path(poses[:, :2], low, resolution, (height, width), robot_radius) & ~occupied] = FREE
    cells[occupied] = OCCUPIED
    grid = OccupancyGrid(cells, resolution, (float(low[0]), float(low[1])), robot_radius)
    return grid, MapCounts(hits, passes)


def _near_path(
    points: np.ndarray, low: np.ndarray, resolution: float, shape: tuple[int, int], radius: float
) -> np.ndarray:
    """Cells whose centre lies within ``radius`` (at least half a cell) of the polyline through ``points``."""
    steps = np.hypot(*np.diff(points, axis=0).T)
    spacing = resolution / 2
    counts = np.maximum(np.ceil(steps / spacing).astype(int), 1)
    segment = np.repeat(np.arange(len(counts)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    fractions = np.concatenate([(np.arange(segment.size) - first) / counts[segment], [0.0]])
    starts = np.concatenate([segment, [len(points) - 1]])
    following = np.minimum(starts + 1, len(points) - 1)
    dense = points[starts] + (points[following] - points[starts]) * fractions[:, None]
    reach = max(radius, resolution / 2)
    span = int(math.ceil(reach / resolution))
    near = np.zeros(shape, dtype=bool)
    columns = np.floor((dense[:, 0] - low[0]) / resolution).astype(int)
    rows = np.floor((dense[:, 1] - low[1]) / resolution).astype(int)
    for dj in range(-span, span + 1):  # a few offsets of a small disc, each vectorised over the path
        for di in range(-span, span + 1):
            if math.hypot(di, dj) * resolution > reach + 1e-9 and (di, dj) != (0, 0):
                continue
            j, i = rows + dj, columns + di
            inside = (j >= 0) & (j < shape[0]) & (i >= 0) & (i < shape[1])
            near[j[inside], i[inside]] = True
    return near
