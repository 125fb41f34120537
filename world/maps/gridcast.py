"""The compiled ray caster on occupancy grids: sphere tracing on a distance field, finished cell by cell.

A particle filter casts ``particles x beams`` rays per scan, so this is the
grid maps' hot loop. Each ray alternates two exact moves:

* **sphere tracing** through open space: from a point in a free cell, no
  blocking cell lies closer than that cell's *safe distance* (the Euclidean
  distance from the cell's centre to the nearest blocking cell's centre,
  minus the two half diagonals, ``sqrt(2)`` cells), so the ray jumps that far
  in one step. In a room this crosses metres in a handful of look-ups;
* **cell traversal** (Amanatides and Woo's grid walk) where the safe distance
  is below one cell: the ray visits every cell it enters, in order, and stops
  on the boundary of the first blocking cell. So a hit is the exact crossing
  of the ray with the blocking cell's square (the same squares the PyBullet
  scene builds as boxes), not a sample of it. The walk returns to sphere
  tracing once the safe distance exceeds two cells.

One array holds the safe distances (float32, in cells) with ``-1`` marking blocking
cells, so each step is one memory read. Rays that leave the grid hit
nothing (``inf``); a ray that starts in a blocking cell reads 0.

Measured with ``python -c "from filter_zoo.comparisons.bench_worlds import
bench_worlds; print(bench_worlds())"`` (office grid, 60 beams of the 360-beam
3.5 m lidar, 1,995 clustered particle poses, one thread, on a shared 2-core
2.6 GHz Xeon VM): 15.6 M rays per CPU-second, 100x ``rayTestBatch`` on the
same map, median difference from it 2e-15 m, maximum 1.8 cm (rays through a
box corner). That is below range_libc's lookup-table figure, so particle
filters that accept quantisation get
:class:`~filter_zoo.world.maps.gridlut.GridLookupTable` (243 M rays per
CPU-second there, median difference 1.6 cm); this caster stays the exact one.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy import ndimage

#: Sphere tracing hands over to the cell walk below this safe distance, and takes over again above
#: the second (both in cells); the gap stops the two from alternating every cell along a wall.
_WALK_BELOW = 1.0
_TRACE_ABOVE = 2.0


def safe_distance_field(blocking: np.ndarray) -> np.ndarray:
    """The caster's field: safe step (in cells) per free cell, ``-1`` on blocking cells.

    Parameters
    ----------
    blocking : numpy.ndarray of bool, shape (H, W)
        Cells that stop a ray, row 0 at the lowest ``y``.

    Returns
    -------
    numpy.ndarray of float32, shape (H, W)
    """
    blocking = np.asarray(blocking, dtype=bool)
    if blocking.any():
        centres = ndimage.distance_transform_edt(~blocking)
    else:
        # Nothing to hit: every ray runs to max range or the grid's edge in one jump.
        centres = np.full(blocking.shape, float(sum(blocking.shape)))
    safe = np.maximum(centres - math.sqrt(2.0), 0.0)
    safe[blocking] = -1.0
    return safe.astype(np.float32)


@numba.njit(cache=True, nogil=True, fastmath=False)
def _cast_one(gx: float, gy: float, dx: float, dy: float, safe: np.ndarray, max_t: float) -> float:
    """One ray in cell units: start ``(gx, gy)`` in cells, unit direction, ``safe`` in cells; ``inf`` if no hit."""
    height, width = safe.shape
    t = 0.0
    inv_dx = 1.0 / dx if dx != 0.0 else math.inf
    inv_dy = 1.0 / dy if dy != 0.0 else math.inf
    if gx < 0.0 or gx >= width or gy < 0.0 or gy >= height:
        # A ray starting outside the grid is clipped to where it enters (slab test).
        t_in = 0.0
        t_out = math.inf
        if dx == 0.0:
            if gx < 0.0 or gx >= width:
                return math.inf
        else:
            a = -gx * inv_dx
            b = (width - gx) * inv_dx
            t_in = max(t_in, min(a, b))
            t_out = min(t_out, max(a, b))
        if dy == 0.0:
            if gy < 0.0 or gy >= height:
                return math.inf
        else:
            a = -gy * inv_dy
            b = (height - gy) * inv_dy
            t_in = max(t_in, min(a, b))
            t_out = min(t_out, max(a, b))
        if t_in >= t_out or t_in > max_t:
            return math.inf
        t = t_in + 1e-9
    step_i = 1 if dx > 0.0 else -1
    step_j = 1 if dy > 0.0 else -1
    t_delta_x = abs(inv_dx)
    t_delta_y = abs(inv_dy)
    while True:
        if t > max_t:
            return math.inf
        px = gx + t * dx
        py = gy + t * dy
        if px < 0.0 or py < 0.0:
            return math.inf
        i = int(px)
        j = int(py)
        if i >= width or j >= height:
            return math.inf
        step = safe[j, i]
        if step < 0.0:
            return t
        if step >= _WALK_BELOW:
            t += step
            continue
        # Cell walk from cell (i, j): parameters of the next vertical and horizontal cell boundaries.
        t_next_x = ((i + (1 if dx > 0.0 else 0)) - gx) * inv_dx if dx != 0.0 else math.inf
        t_next_y = ((j + (1 if dy > 0.0 else 0)) - gy) * inv_dy if dy != 0.0 else math.inf
        while True:
            if t_next_x < t_next_y:
                t = t_next_x
                t_next_x += t_delta_x
                i += step_i
                if i < 0 or i >= width:
                    return math.inf
            else:
                t = t_next_y
                t_next_y += t_delta_y
                j += step_j
                if j < 0 or j >= height:
                    return math.inf
            if t > max_t:
                return math.inf
            step = safe[j, i]
            if step < 0.0:
                return t
            if step >= _TRACE_ABOVE:
                # Jump from the boundary point itself: the safe distance holds on the closed cell, and
                # re-locating the point could round it back into the previous cell and stall.
                t += step
                break


@numba.njit(cache=True, nogil=True, fastmath=False)
def cast_grid_kernel(
    poses: np.ndarray,
    cos_beam: np.ndarray,
    sin_beam: np.ndarray,
    safe: np.ndarray,
    x0: float,
    y0: float,
    resolution: float,
    max_range: float,
    ranges: np.ndarray,
) -> None:
    """Fill ``ranges`` (N, B) with the distance from each pose along each beam to the first blocking cell.

    Parameters
    ----------
    poses : float64 array, shape (N, 3)
    cos_beam, sin_beam : float64 arrays, shape (B,)
        Beam directions relative to the heading.
    safe : float32 array, shape (H, W)
        From :func:`safe_distance_field` in cells (divided by the resolution); row 0 at ``y0``.
    x0, y0 : float
        World coordinates of the grid's lower-left corner (m).
    resolution : float
        Cell side (m).
    max_range : float
        Hits beyond it read ``inf``.
    ranges : float64 array, shape (N, B)
        Output.
    """
    inv_res = 1.0 / resolution
    max_t = max_range * inv_res
    for n in range(poses.shape[0]):
        gx = (poses[n, 0] - x0) * inv_res
        gy = (poses[n, 1] - y0) * inv_res
        cos_heading = math.cos(poses[n, 2])
        sin_heading = math.sin(poses[n, 2])
        for b in range(cos_beam.shape[0]):
            dx = cos_heading * cos_beam[b] - sin_heading * sin_beam[b]
            dy = sin_heading * cos_beam[b] + cos_heading * sin_beam[b]
            t = _cast_one(gx, gy, dx, dy, safe, max_t)
            ranges[n, b] = t * resolution if t <= max_t else math.inf


def cast_grid(
    poses: np.ndarray,
    beam_angles: np.ndarray,
    safe: np.ndarray,
    origin: tuple[float, float],
    resolution: float,
    max_range: float,
) -> np.ndarray:
    """Ranges (N, B) from poses (N, 3) along beam angles (B,) on a grid's safe field (see the module docstring)."""
    poses = np.ascontiguousarray(np.atleast_2d(np.asarray(poses, dtype=float)))
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3) or (3,), got {np.shape(poses)}")
    angles = np.asarray(beam_angles, dtype=float).reshape(-1)
    ranges = np.empty((poses.shape[0], angles.size))
    cast_grid_kernel(
        poses,
        np.cos(angles),
        np.sin(angles),
        safe,
        float(origin[0]),
        float(origin[1]),
        float(resolution),
        float(max_range),
        ranges,
    )
    return ranges
