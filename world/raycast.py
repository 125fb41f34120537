"""The compiled ray-casting kernel behind :meth:`filter_zoo.world.arena.Arena.cast`.

Estimators cast ``particles x beams`` rays every step, so this is the hottest
loop in the project. A fused numba loop does it in one pass over memory with
no temporaries: per ray, two multiplies turn the pose's heading by the beam
angle (no trigonometry per ray), then closed-form ray/line and ray/circle
intersections. This is the only implementation; the arena validates
arguments and shapes and calls it. Compilation is cached on disk
(``cache=True``), so only the first process on a machine pays for it.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Surface index for rays that hit nothing within range.
NO_SURFACE = -1


@numba.njit(cache=True, fastmath=False, nogil=True, inline="always")
def ray_circle_distance(x: float, y: float, dx: float, dy: float, cx: float, cy: float, radius: float) -> float:
    """Distance along the unit direction ``(dx, dy)`` from ``(x, y)`` to a circle, ``inf`` for a miss.

    ``|m + t d|^2 = r^2`` with ``m = (x - cx, y - cy)`` and ``|d| = 1``: ``t^2 + 2 b t + q = 0``.
    A ray that starts inside the disc (``q < 0``) ignores it, as Bullet's does, and so does
    one pointing away from its centre (``b >= 0``).
    """
    mx = x - cx
    my = y - cy
    b = mx * dx + my * dy
    if b >= 0.0:
        return math.inf
    q = mx * mx + my * my - radius * radius
    if q < 0.0:
        return math.inf
    discriminant = b * b - q
    if discriminant < 0.0:
        return math.inf
    return -b - math.sqrt(discriminant)


@numba.njit(cache=True, fastmath=False, nogil=True, inline="always")
def range_gradient(
    normal_x: float, normal_y: float, dx: float, dy: float, distance: float
) -> tuple[float, float, float]:
    """``d range / d (x, y, theta)`` of a ray of unit direction ``(dx, dy)`` hitting a surface of normal ``n``.

    Moving the origin by ``dp`` moves the hit along the ray by ``-(n . dp) / (n . d)``;
    turning the ray sweeps the hit point sideways by ``distance`` per radian. Zero for
    a ray parallel to the surface (``n . d = 0``), where the range is not differentiable.
    """
    facing = normal_x * dx + normal_y * dy
    if facing == 0.0:
        return 0.0, 0.0, 0.0
    scale = -1.0 / facing
    return scale * normal_x, scale * normal_y, scale * distance * (normal_y * dx - normal_x * dy)


@numba.njit(cache=True, fastmath=False, nogil=True)
def cast_kernel(
    poses: np.ndarray,
    cos_beam: np.ndarray,
    sin_beam: np.ndarray,
    bounds: np.ndarray,
    cylinders: np.ndarray,
    max_range: float,
    ranges: np.ndarray,
    surface: np.ndarray,
    jacobian: np.ndarray,
) -> None:
    """Fill ``ranges`` (N, B), ``surface`` (N, B) and optionally ``jacobian`` (N, B, 3) in place.

    Parameters
    ----------
    poses : float64 array, shape (N, 3)
    cos_beam, sin_beam : float64 arrays, shape (B,)
        Cosine and sine of the beam angles relative to the heading.
    bounds : float64 array, shape (4,)
        ``x_min, x_max, y_min, y_max`` of the walls' inner faces.
    cylinders : float64 array, shape (C, 3)
        ``x, y, radius`` per cylinder.
    max_range : float
        Hits beyond it are reported as ``inf`` with surface :data:`NO_SURFACE`.
    ranges, surface : output arrays, shape (N, B)
        Surfaces are 0..3 for the east, west, north and south walls and
        ``4 + c`` for cylinder ``c``.
    jacobian : output array, shape (N, B, 3), or (0, 0, 3) to skip it
        ``d range / d (x, y, theta)``; zero where nothing is hit. For a ray
        ``p + r d(phi)`` meeting a surface with normal ``n`` at the hit point,
        implicit differentiation of the surface equation gives
        ``dr/dp = -n / (n . d)`` and ``dr/dtheta = -r (n . d') / (n . d)``
        with ``d' = (-sin phi, cos phi)``: one formula for walls (constant
        normal) and cylinders (normal from the centre to the hit point).
    """
    want_jacobian = jacobian.shape[0] > 0
    x_min, x_max, y_min, y_max = bounds[0], bounds[1], bounds[2], bounds[3]
    beams = cos_beam.shape[0]
    for i in range(poses.shape[0]):
        x = poses[i, 0]
        y = poses[i, 1]
        cos_heading = math.cos(poses[i, 2])
        sin_heading = math.sin(poses[i, 2])
        for j in range(beams):
            # Direction of beam j: the heading rotated by the beam angle.
            dx = cos_heading * cos_beam[j] - sin_heading * sin_beam[j]
            dy = sin_heading * cos_beam[j] + cos_heading * sin_beam[j]
            best = math.inf
            hit = NO_SURFACE
            if dx > 0.0:
                t = (x_max - x) / dx
                if t >= 0.0:
                    best = t
                    hit = 0
            elif dx < 0.0:
                t = (x_min - x) / dx
                if t >= 0.0:
                    best = t
                    hit = 1
            if dy > 0.0:
                t = (y_max - y) / dy
                if t >= 0.0 and t < best:
                    best = t
                    hit = 2
            elif dy < 0.0:
                t = (y_min - y) / dy
                if t >= 0.0 and t < best:
                    best = t
                    hit = 3
            for c in range(cylinders.shape[0]):
                t = ray_circle_distance(x, y, dx, dy, cylinders[c, 0], cylinders[c, 1], cylinders[c, 2])
                if t < best:
                    best = t
                    hit = 4 + c
            if best <= max_range:
                ranges[i, j] = best
                surface[i, j] = hit
            else:
                ranges[i, j] = math.inf
                surface[i, j] = NO_SURFACE
            if want_jacobian:
                d_x = 0.0
                d_y = 0.0
                d_theta = 0.0
                if best <= max_range:
                    if hit == 0:
                        normal_x, normal_y = 1.0, 0.0
                    elif hit == 1:
                        normal_x, normal_y = -1.0, 0.0
                    elif hit == 2:
                        normal_x, normal_y = 0.0, 1.0
                    elif hit == 3:
                        normal_x, normal_y = 0.0, -1.0
                    else:
                        normal_x = x + best * dx - cylinders[hit - 4, 0]
                        normal_y = y + best * dy - cylinders[hit - 4, 1]
                    d_x, d_y, d_theta = range_gradient(normal_x, normal_y, dx, dy, best)
                jacobian[i, j, 0] = d_x
                jacobian[i, j, 1] = d_y
                jacobian[i, j, 2] = d_theta
