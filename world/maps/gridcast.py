"""The compiled ray caster on occupancy grids: sphere tracing on a distance field, finished cell by cell.

A particle filter casts ``particles x beams`` rays per scan, so this is the
grid maps' hot loop. Each step of a ray reads one cell of a *safe field* and
makes one of two exact moves:

* **a jump** through open space. A free cell's safe value is the smallest
  distance between its square and any blocking cell's square, in cells: the
  Euclidean distance transform of the blocking cells grown by one cell in
  every direction, so ``sqrt(max(|a| - 1, 0)^2 + max(|b| - 1, 0)^2)`` for the
  nearest blocking cell ``(a, b)`` cells away. From any point of the cell no
  obstacle lies closer, so the ray moves that far at once: in a room it
  crosses metres in a handful of reads;
* **a cell step** (Amanatides and Woo's grid walk) from a cell that touches a
  blocking cell (safe value 0): the ray moves to the boundary of the next
  cell it enters. So a hit is the exact crossing of the ray with the blocking
  cell's square (the same squares the PyBullet scene builds as boxes), not a
  sample of it.

The field is framed by one cell on each side marked :data:`OUTSIDE`, and the
frame counts as blocking for the distances, so no jump leaves the grid and
no step needs a bounds check: a ray reads either a hit (:data:`HIT`), the
frame (it left the grid: ``inf``) or a free cell. A ray that starts in a
blocking cell reads 0.

Each step is a chain of dependent operations (read the cell, move, find the
next cell, read it), so a single ray leaves most of the core idle. The batch
kernel keeps three rays in flight and advances them in turn, so their chains
overlap: 1.45x the rays per second of one ray at a time on the office bench
below (two rays gave 1.3x, four no more than three). The three slots are
written out as plain local variables because numba keeps only those in
registers: the same loop over a tuple or an array of slots ran 2.5-4x slower.

Measured with ``filter-zoo bench`` (case ``grid_maps``: office grid 400 x 400
cells at 5 cm, 60 beams of the 360-beam 3.5 m lidar, 1,995 clustered
particle poses, one thread, on a shared 2-core AMD EPYC VM): see the README's
performance table for the current figures beside ``rayTestBatch``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy import ndimage

#: Safe-field value of a blocking cell: a ray that reads it has hit.
HIT = -1.0
#: Safe-field value of the one-cell frame around the grid: a ray that reads it has left the grid.
OUTSIDE = -2.0
#: Stand-in for ``1 / 0`` along an axis the ray does not move on: it keeps that axis's boundary out of reach.
_NEVER = 1e300


def safe_distance_field(blocking: np.ndarray) -> np.ndarray:
    """The caster's field for a grid: safe jump (cells) per free cell, framed (see the module docstring).

    Parameters
    ----------
    blocking : numpy.ndarray of bool, shape (H, W)
        Cells that stop a ray, row 0 at the lowest ``y``.

    Returns
    -------
    numpy.ndarray of float32, shape (H + 2, W + 2)
        Cell ``(j, i)`` of the grid is entry ``(j + 1, i + 1)``. Free cells
        hold their safe distance (0 where they touch a blocking cell, else
        at least 1), blocking cells :data:`HIT`, the frame :data:`OUTSIDE`.
    """
    framed = np.pad(np.asarray(blocking, dtype=bool), 1, constant_values=True)
    # Square-to-square distance to the nearest blocking cell = centre distance to the blocking cells grown by
    # one cell (the 3 x 3 dilation): a lower bound on the distance from any point of the free cell.
    touching = ndimage.binary_dilation(framed, structure=np.ones((3, 3), dtype=bool))
    safe = ndimage.distance_transform_edt(~touching)
    safe[framed] = HIT
    safe[[0, -1], :] = OUTSIDE
    safe[:, [0, -1]] = OUTSIDE
    return safe.astype(np.float32)


@numba.njit(inline="always")
def _start(gx: float, gy: float, dx: float, dy: float, height: int, width: int) -> tuple:
    """Set a ray up in the framed field's cells: ``(t, i, j, ray)``, ``t = inf`` if it never enters the grid.

    ``ray`` is ``(gx, gy, dx, dy, ox, oy, inv_dx, inv_dy, step_i, step_j)``:
    the start, the unit direction, the offsets of the next boundary within a
    cell (1 moving up an axis, else 0), their reciprocal slopes and the cell
    steps. A start outside the grid is moved to where the ray enters it (slab
    test).
    """
    inv_dx = 1.0 / dx if dx != 0.0 else _NEVER
    inv_dy = 1.0 / dy if dy != 0.0 else _NEVER
    ox = 1.0 if dx >= 0.0 else 0.0
    oy = 1.0 if dy >= 0.0 else 0.0
    ray = (gx, gy, dx, dy, ox, oy, inv_dx, inv_dy, 1 if dx >= 0.0 else -1, 1 if dy >= 0.0 else -1)
    low, high_x, high_y = 1.0, width - 1.0, height - 1.0
    t = 0.0
    if not (low <= gx < high_x and low <= gy < high_y):
        t_in, t_out = 0.0, math.inf
        for start, direction, inverse, high in ((gx, dx, inv_dx, high_x), (gy, dy, inv_dy, high_y)):
            if direction == 0.0:
                if not low <= start < high:
                    t_out = -math.inf
            else:
                a, b = (low - start) * inverse, (high - start) * inverse
                t_in, t_out = max(t_in, min(a, b)), min(t_out, max(a, b))
        if t_in >= t_out:
            return math.inf, 0, 0, ray
        t = t_in + 1e-9
    i = min(max(int(gx + t * dx), 1), width - 2)
    j = min(max(int(gy + t * dy), 1), height - 2)
    return t, i, j, ray


@numba.njit(inline="always")
def _step(safe: np.ndarray, t: float, i: int, j: int, ray: tuple, max_t: float) -> tuple:
    """One step of a ray in flight: ``(done, range, t, i, j)``, ``range`` in cells (``inf``: no hit)."""
    s = safe[j, i]
    if s < 0.0 or t > max_t:
        return True, (t if s == HIT and t <= max_t else math.inf), t, i, j
    gx, gy, dx, dy, ox, oy, inv_dx, inv_dy, step_i, step_j = ray
    # Both moves are computed and one is selected, so the choice costs no branch.
    t_jump = t + s
    jump_i, jump_j = int(gx + t_jump * dx), int(gy + t_jump * dy)
    t_x, t_y = (i + ox - gx) * inv_dx, (j + oy - gy) * inv_dy
    x_first = t_x < t_y
    walk_i, walk_j = (i + step_i, j) if x_first else (i, j + step_j)
    if s > 0.0:
        return False, 0.0, t_jump, jump_i, jump_j
    return False, 0.0, min(t_x, t_y), walk_i, walk_j


@numba.njit(cache=True, nogil=True)
def _cast_one(gx: float, gy: float, dx: float, dy: float, safe: np.ndarray, max_t: float) -> float:
    """One ray in the framed field's cells (start ``(gx, gy)``, unit direction): range in cells, ``inf`` if none."""
    height, width = safe.shape
    t, i, j, ray = _start(gx, gy, dx, dy, height, width)
    if t == math.inf:
        return math.inf
    while True:
        done, value, t, i, j = _step(safe, t, i, j, ray, max_t)
        if done:
            return value


@numba.njit(inline="always")
def _launch(pose: int, beam: int, starts: np.ndarray, cos_beam: np.ndarray, sin_beam: np.ndarray, safe):
    """Beam ``beam`` of pose ``pose``, set up: ``(t, i, j, ray)`` as :func:`_start`."""
    gx, gy, cos_heading, sin_heading = starts[pose, 0], starts[pose, 1], starts[pose, 2], starts[pose, 3]
    dx = cos_heading * cos_beam[beam] - sin_heading * sin_beam[beam]
    dy = sin_heading * cos_beam[beam] + cos_heading * sin_beam[beam]
    return _start(gx, gy, dx, dy, safe.shape[0], safe.shape[1])


@numba.njit(cache=True, nogil=True)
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
    safe : float32 array, shape (H + 2, W + 2)
        From :func:`safe_distance_field` (framed, in cells); grid row 0 at ``y0``.
    x0, y0 : float
        World coordinates of the grid's lower-left corner (m).
    resolution : float
        Cell side (m).
    max_range : float
        Hits beyond it read ``inf``.
    ranges : float64 array, shape (N, B), C-contiguous
        Output.
    """
    inv_res = 1.0 / resolution
    max_t = max_range * inv_res
    # Start of each pose in the framed field's cells (the frame shifts the grid by one cell), and its heading.
    starts = np.empty((poses.shape[0], 4))
    starts[:, 0] = (poses[:, 0] - x0) * inv_res + 1.0
    starts[:, 1] = (poses[:, 1] - y0) * inv_res + 1.0
    starts[:, 2] = np.cos(poses[:, 2])
    starts[:, 3] = np.sin(poses[:, 2])
    beams = cos_beam.shape[0]
    total = poses.shape[0] * beams
    out = ranges.reshape(total)
    # Three rays in flight (see the module docstring), each slot refilled as soon as its ray ends; two
    # overlapped chains gave 1.3x one, three 1.45x, four no more (same run, office bench).
    upcoming = pose = beam = 0
    a_on = b_on = c_on = False
    a_index = b_index = c_index = 0
    a_t = b_t = c_t = 0.0
    a_i = a_j = b_i = b_j = c_i = c_j = 0
    a_ray = b_ray = c_ray = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    while True:
        while not a_on and upcoming < total:
            a_index, upcoming = upcoming, upcoming + 1
            a_t, a_i, a_j, a_ray = _launch(pose, beam, starts, cos_beam, sin_beam, safe)
            pose, beam = (pose, beam + 1) if beam + 1 < beams else (pose + 1, 0)
            a_on = a_t != math.inf
            if not a_on:
                out[a_index] = math.inf
        while not b_on and upcoming < total:
            b_index, upcoming = upcoming, upcoming + 1
            b_t, b_i, b_j, b_ray = _launch(pose, beam, starts, cos_beam, sin_beam, safe)
            pose, beam = (pose, beam + 1) if beam + 1 < beams else (pose + 1, 0)
            b_on = b_t != math.inf
            if not b_on:
                out[b_index] = math.inf
        while not c_on and upcoming < total:
            c_index, upcoming = upcoming, upcoming + 1
            c_t, c_i, c_j, c_ray = _launch(pose, beam, starts, cos_beam, sin_beam, safe)
            pose, beam = (pose, beam + 1) if beam + 1 < beams else (pose + 1, 0)
            c_on = c_t != math.inf
            if not c_on:
                out[c_index] = math.inf
        if not (a_on or b_on or c_on):
            return
        if a_on:
            done, value, a_t, a_i, a_j = _step(safe, a_t, a_i, a_j, a_ray, max_t)
            if done:
                out[a_index] = value * resolution
                a_on = False
        if b_on:
            done, value, b_t, b_i, b_j = _step(safe, b_t, b_i, b_j, b_ray, max_t)
            if done:
                out[b_index] = value * resolution
                b_on = False
        if c_on:
            done, value, c_t, c_i, c_j = _step(safe, c_t, c_i, c_j, c_ray, max_t)
            if done:
                out[c_index] = value * resolution
                c_on = False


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
