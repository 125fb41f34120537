"""The arena: a square walled room with cylindrical obstacles.

All poses are ``(x, y, theta)`` in one world frame; the arena's centre need not
be the origin (the reference assignment's Exercise 3 part (d): a robot started at
(1, 1) must localise just as well as one started at (0, 0)).

The analytic ray caster here is the map every estimator uses for its expected
readings, so it is exact (closed-form ray/line and ray/circle intersections) and
vectorised over poses and beams.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal, overload

import numpy as np

from filter_zoo.world.compiling import read_only
from filter_zoo.world.maps.raycast import cast_kernel
from filter_zoo.world.validation import (
    quoted,
    require_coordinate,
    require_extent,
    require_finite,
    require_generator,
)

#: Surface indices 0..3 are the walls in this order; cylinders follow from 4.
WALL_NAMES = ("east", "west", "north", "south")
#: Most rejection-sampling batches :meth:`Arena.sample_valid` draws before it gives up. Each batch expects
#: 1.1 times the poses still missing, so a correct area estimate needs one or two; 50 fail only when the
#: free area is far below its estimate (below the grid's resolution).
SAMPLE_BATCHES = 50
#: Most cylinders an arena may have: every ray and validity test visits each one (a map with more
#: obstacles is a polygon map or an occupancy grid).
MAX_CYLINDERS = 1_000


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylindrical obstacle.

    Parameters
    ----------
    x, y : float
        Centre in the world frame (m), within +-``MAX_COORDINATE`` (1e6 m).
    radius : float
        Radius (m), in (0, ``MAX_EXTENT``] (1e6 m).
    """

    x: float
    y: float
    radius: float = 0.3

    def __post_init__(self) -> None:
        require_coordinate("cylinder.x", self.x)
        require_coordinate("cylinder.y", self.y)
        require_extent("cylinder.radius", self.radius)


def _default_cylinders() -> tuple[Cylinder, ...]:
    return (Cylinder(0.5, 0.6, 0.3),)


@dataclass(frozen=True)
class Arena:
    """A square arena with walls at ``centre +- half_size`` and cylinders inside.

    Parameters
    ----------
    half_size : float
        Distance from the centre to each wall's inner face (m), in (0, 1e6]. Default 2.0, the
        assignment's ``WALL_OFFSET``.
    centre : tuple of float
        Arena centre ``(x, y)`` in the world frame (m), each within +-1e6 m.
    cylinders : tuple of Cylinder
        Obstacles, in world coordinates, at most :data:`MAX_CYLINDERS`. Default: one of radius
        0.3 m at (0.5, 0.6).
    robot_radius : float
        Radius of the (disc-shaped) robot (m); validity keeps the whole disc clear.

    Raises
    ------
    ValueError
        If a field is non-finite or outside its documented range
        (:mod:`filter_zoo.world.validation`), there are more than
        :data:`MAX_CYLINDERS` cylinders, or a cylinder does not lie inside the
        walls. The message names the field and its value.
    """

    half_size: float = 2.0
    centre: tuple[float, float] = (0.0, 0.0)
    cylinders: tuple[Cylinder, ...] = field(default_factory=_default_cylinders)
    robot_radius: float = 0.0525

    def __post_init__(self) -> None:
        require_extent("arena.half_size", self.half_size)
        if np.shape(self.centre) != (2,):
            raise ValueError(f"arena.centre must be (x, y), got {quoted(self.centre)}")
        require_coordinate("arena.centre", self.centre)
        if len(self.cylinders) > MAX_CYLINDERS:
            raise ValueError(
                f"arena.cylinders has {len(self.cylinders)} cylinders, more than MAX_CYLINDERS={MAX_CYLINDERS}"
            )
        require_finite("arena.robot_radius", self.robot_radius)
        if not 0.0 <= self.robot_radius < self.half_size:
            raise ValueError(
                f"arena.robot_radius must be in [0, half_size={self.half_size}), got {self.robot_radius!r}"
            )
        object.__setattr__(self, "centre", (float(self.centre[0]), float(self.centre[1])))
        object.__setattr__(self, "cylinders", tuple(self.cylinders))
        for index, cylinder in enumerate(self.cylinders):
            if not isinstance(cylinder, Cylinder):
                raise ValueError(f"arena.cylinders[{index}] must be a Cylinder, got {quoted(cylinder)}")
            reach = max(abs(cylinder.x - self.centre[0]), abs(cylinder.y - self.centre[1]))
            if reach + cylinder.radius > self.half_size:
                raise ValueError(
                    f"arena.cylinders[{index}] = {cylinder!r} lies outside the walls "
                    f"(half_size={self.half_size}, centre={self.centre})"
                )
        if self.valid_area() <= 0:
            # Checked here, once, so nothing downstream (sampling, priors, filters) meets an arena with no room.
            raise ValueError(
                f"arena.cylinders leave no free area for a robot of arena.robot_radius={self.robot_radius} "
                f"(half_size={self.half_size}, {len(self.cylinders)} cylinders): shrink or remove cylinders"
            )

    # ------------------------------------------------------------------ geometry
    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Inner faces of the walls ``(x_min, x_max, y_min, y_max)`` (m)."""
        cx, cy = self.centre
        h = self.half_size
        return cx - h, cx + h, cy - h, cy + h

    @property
    def cylinder_array(self) -> np.ndarray:
        """Cylinders as an array of shape (C, 3): columns x, y, radius."""
        if not self.cylinders:
            return np.zeros((0, 3))
        return np.array([(c.x, c.y, c.radius) for c in self.cylinders], dtype=float)

    @cached_property
    def kernel_geometry(self) -> tuple[np.ndarray, np.ndarray]:
        """The caster's inputs, built once (the arena is frozen): wall bounds (4,) and cylinders (C, 3), read-only.

        Rebuilding them from the dataclass fields cost more than casting a
        Kalman filter's few probe rays, at every call.
        """
        bounds = np.array(self.bounds, dtype=float)
        cylinders = np.ascontiguousarray(self.cylinder_array, dtype=float)
        bounds.setflags(write=False)
        cylinders.setflags(write=False)
        return bounds, cylinders

    def __getstate__(self) -> dict:
        """The fields without the caster's cache, which is rebuilt read-only where it is unpickled.

        Unpickled, the cached arrays would be writable, and numba compiles its kernels again for writable
        inputs: a sweep's workers would each compile what the parent had.
        """
        state = dict(self.__dict__)
        state.pop("kernel_geometry", None)
        return state

    def translated(self, dx: float, dy: float) -> Arena:
        """The same arena moved by ``(dx, dy)``, cylinders included."""
        return Arena(
            half_size=self.half_size,
            centre=(self.centre[0] + dx, self.centre[1] + dy),
            cylinders=tuple(Cylinder(c.x + dx, c.y + dy, c.radius) for c in self.cylinders),
            robot_radius=self.robot_radius,
        )

    def is_valid(self, poses: np.ndarray) -> np.ndarray:
        """Whether the robot disc at each pose lies inside the walls and clear of every cylinder.

        Parameters
        ----------
        poses : array_like, shape (..., 2) or (..., 3)
            Positions (heading, if given, is ignored).

        Returns
        -------
        numpy.ndarray of bool, shape (...)
            False for non-finite positions.
        """
        poses = np.asarray(poses, dtype=float)
        x = poses[..., 0]
        y = poses[..., 1]
        x_min, x_max, y_min, y_max = self.bounds
        r = self.robot_radius
        with np.errstate(invalid="ignore"):
            valid = (x >= x_min + r) & (x <= x_max - r) & (y >= y_min + r) & (y <= y_max - r)
            for cylinder in self.cylinders:
                clearance = cylinder.radius + r
                valid &= (x - cylinder.x) ** 2 + (y - cylinder.y) ** 2 >= clearance**2
        return valid

    def sample_valid(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` poses uniformly over the valid region, headings uniform on [-pi, pi).

        Rejection sampling in vectorised batches sized from the valid area
        fraction, so the expected number of batches is barely above one. At
        most :data:`SAMPLE_BATCHES` batches are drawn, so a free area too small
        to hit ends in an error instead of a hang.

        Returns
        -------
        numpy.ndarray, shape (n, 3)

        Raises
        ------
        ValueError
            If ``n`` is negative, or fewer than ``n`` valid poses turned up in
            :data:`SAMPLE_BATCHES` batches (the free area is a tiny fraction of the square).
        """
        require_generator("rng", rng)
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        x_min, x_max, y_min, y_max = self.bounds
        r = self.robot_radius
        acceptance = max(self.valid_area() / (2 * (self.half_size - r)) ** 2, 1e-3)
        chunks: list[np.ndarray] = []
        found = 0
        for _ in range(SAMPLE_BATCHES):
            if found >= n:
                break
            batch = int(math.ceil((n - found) / acceptance * 1.1)) + 16
            xy = np.column_stack(
                (
                    rng.uniform(x_min + r, x_max - r, batch),
                    rng.uniform(y_min + r, y_max - r, batch),
                )
            )
            xy = xy[self.is_valid(xy)]
            chunks.append(xy)
            found += len(xy)
        if found < n:
            raise ValueError(
                f"arena.sample_valid: only {found} of n={n} valid poses in {SAMPLE_BATCHES} batches; "
                f"the free area ({self.valid_area():.3g} m^2) is too small a fraction of the arena to sample"
            )
        positions = np.concatenate(chunks)[:n] if chunks else np.zeros((0, 2))
        headings = rng.uniform(-math.pi, math.pi, n)
        return np.column_stack((positions, headings))

    def _cylinders_disjoint_and_inside(self) -> bool:
        r = self.robot_radius
        x_min, x_max, y_min, y_max = self.bounds
        cyl = self.cylinder_array
        grown = cyl[:, 2] + r
        inside = (
            (cyl[:, 0] - grown >= x_min + r)
            & (cyl[:, 0] + grown <= x_max - r)
            & (cyl[:, 1] - grown >= y_min + r)
            & (cyl[:, 1] + grown <= y_max - r)
        )
        if not inside.all():
            return False
        gaps = np.hypot(cyl[:, None, 0] - cyl[None, :, 0], cyl[:, None, 1] - cyl[None, :, 1])
        touching = gaps < grown[:, None] + grown[None, :]
        np.fill_diagonal(touching, False)
        return not touching.any()

    def valid_area(self) -> float:
        """Area (m^2) of the region the robot's centre may occupy."""
        side = 2 * (self.half_size - self.robot_radius)
        if self._cylinders_disjoint_and_inside():
            grown = self.cylinder_array[:, 2] + self.robot_radius
            return float(side**2 - np.pi * np.sum(grown**2))
        return self._grid_moments()[0]

    def uniform_moments(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and covariance of the uniform distribution over valid poses.

        Position moments are exact (square minus discs) when the grown
        cylinders are disjoint and inside the walls, otherwise from a fine
        deterministic grid. The heading is uniform on a circle: its mean is taken
        as 0 and its variance as that of a uniform on (-pi, pi], ``pi^2 / 3``,
        and it is uncorrelated with position.

        Returns
        -------
        mean : numpy.ndarray, shape (3,)
        cov : numpy.ndarray, shape (3, 3)
        """
        if self._cylinders_disjoint_and_inside():
            a = self.half_size - self.robot_radius
            cx, cy = self.centre
            square_area = (2 * a) ** 2
            cyl = self.cylinder_array
            grown = cyl[:, 2] + self.robot_radius
            disc_area = np.pi * grown**2
            area = square_area - disc_area.sum()
            centres = np.vstack(([cx, cy], cyl[:, :2]))
            weights = np.concatenate(([square_area], -disc_area))
            spreads = np.concatenate(([a**2 / 3], grown**2 / 4))
            mean_xy = weights @ centres / area
            second = (np.einsum("k,ki,kj->ij", weights, centres, centres) + np.eye(2) * (weights @ spreads)) / area
            cov_xy = second - np.outer(mean_xy, mean_xy)
        else:
            _, mean_xy, cov_xy = self._grid_moments()
        mean = np.array([mean_xy[0], mean_xy[1], 0.0])
        cov = np.zeros((3, 3))
        cov[:2, :2] = cov_xy
        cov[2, 2] = np.pi**2 / 3
        return mean, cov

    def _grid_moments(self, cells: int = 600) -> tuple[float, np.ndarray, np.ndarray]:
        x_min, x_max, y_min, y_max = self.bounds
        r = self.robot_radius
        xs = np.linspace(x_min + r, x_max - r, cells)
        ys = np.linspace(y_min + r, y_max - r, cells)
        grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
        inside = grid[self.is_valid(grid)]
        if not len(inside):
            return 0.0, np.full(2, np.nan), np.full((2, 2), np.nan)
        area = (x_max - x_min - 2 * r) * (y_max - y_min - 2 * r) * len(inside) / len(grid)
        return float(area), inside.mean(axis=0), np.cov(inside.T, bias=True)

    # ------------------------------------------------------------------ ray casting
    @overload
    def cast(
        self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float, return_surface: Literal[False] = False
    ) -> np.ndarray: ...
    @overload
    def cast(
        self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float, return_surface: Literal[True]
    ) -> tuple[np.ndarray, np.ndarray]: ...
    def cast(
        self,
        poses: np.ndarray,
        beam_angles: np.ndarray,
        max_range: float,
        return_surface: bool = False,
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Exact ranges from each pose along each beam to the first wall or cylinder.

        Rays start at the robot's centre. A ray that starts inside a cylinder
        ignores it (as Bullet's ray test does); a ray that starts outside the
        walls still reports the first wall line it crosses going forward.

        Parameters
        ----------
        poses : array_like, shape (N, 3) or (3,)
            Poses ``(x, y, theta)``.
        beam_angles : array_like, shape (B,)
            Beam directions relative to the heading (rad).
        max_range : float
            Readings beyond this are ``inf``.
        return_surface : bool
            Also return which surface each ray hit: 0..3 for the walls in
            :data:`WALL_NAMES` order, ``4 + c`` for cylinder ``c`` and
            :data:`~filter_zoo.world.maps.raycast.NO_SURFACE` for none within range.

        Returns
        -------
        ranges : numpy.ndarray, shape (N, B) (or (B,) for one pose)
        surface : numpy.ndarray of int, same shape, if ``return_surface``
        """
        poses = np.asarray(poses, dtype=float)
        ranges, surface, _ = self._run_kernel(poses, beam_angles, max_range, jacobian=False)
        if poses.ndim == 1:
            ranges, surface = ranges[0], surface[0]
        return (ranges, surface) if return_surface else ranges

    def _run_kernel(
        self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float, jacobian: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        poses = np.ascontiguousarray(np.atleast_2d(np.asarray(poses, dtype=float)))
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"poses must have shape (N, 3) or (3,), got {np.shape(poses)}")
        angles = np.asarray(beam_angles, dtype=float).reshape(-1)
        count, beams = poses.shape[0], angles.size
        ranges = np.empty((count, beams))
        surface = np.empty((count, beams), dtype=np.int64)
        derivatives = np.empty((count, beams, 3) if jacobian else (0, 0, 3))
        cast_kernel(
            read_only(poses),
            np.cos(angles),
            np.sin(angles),
            *self.kernel_geometry,
            float(max_range),
            ranges,
            surface,
            derivatives,
        )
        return ranges, surface, derivatives

    def cast_jacobian(
        self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ranges and their exact derivatives with respect to ``(x, y, theta)``.

        Computed in the same compiled pass as the ranges (the derivation is in
        :func:`filter_zoo.world.maps.raycast.cast_kernel`).

        Parameters
        ----------
        poses : numpy.ndarray, shape (N, 3)
        beam_angles : numpy.ndarray, shape (B,)
        max_range : float

        Returns
        -------
        ranges : numpy.ndarray, shape (N, B)
            As :meth:`cast`.
        jacobian : numpy.ndarray, shape (N, B, 3)
            Zero where the beam hits nothing within range.
        surface : numpy.ndarray of int, shape (N, B)
            As :meth:`cast` with ``return_surface=True``.
        """
        ranges, surface, jacobian = self._run_kernel(poses, beam_angles, max_range, jacobian=True)
        return ranges, jacobian, surface
