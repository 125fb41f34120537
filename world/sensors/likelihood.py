"""The likelihood-field measurement model as amcl uses it, on occupancy grids.

For a reading ``r`` along beam ``b`` from pose ``(x, y, theta)`` the end point
is ``e = (x, y) + r (cos(theta + b), sin(theta + b))``, and with ``d(e)`` the
distance from ``e`` to the nearest occupied cell (amcl's ``occ_dist``: a
distance transform computed once per map, ``scipy.ndimage.distance_transform_edt``
between cell centres, capped at ``laser_likelihood_max_dist``; end points off
the grid get the cap) the reading's likelihood is amcl's

``p(r) = z_hit exp(-d(e)^2 / (2 sigma_hit^2)) + z_rand / range_max``

(amcl leaves the Gaussian unnormalised, and so does this). Readings at or
beyond ``range_max``, below ``range_min`` or not finite carry no end point:
amcl skips them; here they score ``log z_max``, the same for every pose, so
particle weights are amcl's. Beams are independent: the log-likelihood of a
scan is the sum over the beams the lidar's ``max_beams`` keeps (amcl's own
update sums ``p^3`` instead of multiplying, a heuristic not used here).

``interpolation="nearest"`` reads ``d`` at the end point's cell, as amcl does.
``"bilinear"`` interpolates ``d`` between cell centres, which makes it
continuous and piecewise differentiable: :meth:`LikelihoodFieldModel.gradient`
and :meth:`LikelihoodFieldModel.distances` with ``jacobian=True`` differentiate
exactly that interpolant (the distance field's gradient), for Gaussian filters.

Parameter names and defaults are ROS 1 amcl's (``laser_z_hit`` 0.95,
``laser_z_rand`` 0.05, ``laser_z_max`` 0.05, ``laser_sigma_hit`` 0.2,
``laser_likelihood_max_dist`` 2.0, without the ``laser_`` prefix as in nav2,
whose defaults differ: z_hit 0.5, z_rand 0.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np

from filter_zoo.world.compiling import read_only
from filter_zoo.world.maps.grid import OccupancyGrid
from filter_zoo.world.sensors.lidar import Lidar
from filter_zoo.world.validation import require_non_negative, require_positive, require_probability

INTERPOLATIONS = ("nearest", "bilinear")


@numba.njit(cache=True, nogil=True, inline="always")
def _at(field: np.ndarray, i: int, j: int, cap: float) -> float:
    """The field at cell (row j, column i); the cap off the grid."""
    if 0 <= i < field.shape[1] and 0 <= j < field.shape[0]:
        return field[j, i]
    return cap


@numba.njit(cache=True, nogil=True, inline="always")
def _end_point(x: float, y: float, phi: float, r: float, x0: float, y0: float, inv_res: float) -> tuple:
    """Grid coordinates (in cells, from the origin) of the end point of reading ``r`` at heading ``phi``, and cos, sin.

    The one placement both kernels use, so a table read at an end point is
    read at the cell the distance field would be.
    """
    cos_phi = math.cos(phi)
    sin_phi = math.sin(phi)
    return (x + r * cos_phi - x0) * inv_res, (y + r * sin_phi - y0) * inv_res, cos_phi, sin_phi


@numba.njit(cache=True, nogil=True)
def _endpoint_distances(
    poses: np.ndarray,
    readings: np.ndarray,
    beam_angles: np.ndarray,
    field: np.ndarray,
    x0: float,
    y0: float,
    resolution: float,
    cap: float,
    bilinear: bool,
    distances: np.ndarray,
    jacobian: np.ndarray,
) -> None:
    """Fill ``distances`` (N, B) and, if ``jacobian`` has N rows, ``d distance / d pose`` (N, B, 3).

    ``readings`` (N, B) are finite in-range readings or NaN (no end point:
    distance NaN, zero derivative). ``field`` (H, W) holds the capped distance
    at cell centres.
    """
    height, width = field.shape
    want_jacobian = jacobian.shape[0] > 0
    inv_res = 1.0 / resolution
    for n in range(poses.shape[0]):
        x = poses[n, 0]
        y = poses[n, 1]
        for b in range(beam_angles.shape[0]):
            r = readings[n, b]
            d_ex = 0.0
            d_ey = 0.0
            if r != r:
                value = math.nan
            else:
                gx, gy, cos_phi, sin_phi = _end_point(x, y, poses[n, 2] + beam_angles[b], r, x0, y0, inv_res)
                if not bilinear:
                    value = cap if gx < 0.0 or gy < 0.0 or gx >= width or gy >= height else field[int(gy), int(gx)]
                else:
                    # Bilinear between cell centres; beyond the outer centres the field is the cap.
                    u = gx - 0.5
                    v = gy - 0.5
                    i = int(math.floor(u))
                    j = int(math.floor(v))
                    fu = u - i
                    fv = v - j
                    c00 = _at(field, i, j, cap)
                    c10 = _at(field, i + 1, j, cap)
                    c01 = _at(field, i, j + 1, cap)
                    c11 = _at(field, i + 1, j + 1, cap)
                    value = (1 - fu) * (1 - fv) * c00 + fu * (1 - fv) * c10 + (1 - fu) * fv * c01 + fu * fv * c11
                    d_ex = ((1 - fv) * (c10 - c00) + fv * (c11 - c01)) * inv_res
                    d_ey = ((1 - fu) * (c01 - c00) + fu * (c11 - c10)) * inv_res
                if want_jacobian:
                    # The end point moves with the pose: de/dx = (1, 0), de/dy = (0, 1), de/dtheta = r (-sin, cos).
                    jacobian[n, b, 0] = d_ex
                    jacobian[n, b, 1] = d_ey
                    jacobian[n, b, 2] = r * (cos_phi * d_ey - sin_phi * d_ex)
            distances[n, b] = value
            if want_jacobian and r != r:
                jacobian[n, b, 0] = 0.0
                jacobian[n, b, 1] = 0.0
                jacobian[n, b, 2] = 0.0


@numba.njit(cache=True, nogil=True)
def _nearest_log_densities(
    poses: np.ndarray,
    readings: np.ndarray,
    beam_angles: np.ndarray,
    log_density: np.ndarray,
    x0: float,
    y0: float,
    resolution: float,
    off_grid: float,
    missing: float,
    out: np.ndarray,
) -> None:
    """Fill ``out`` (N, B) with each beam's ``log p``, read at its end point's cell.

    ``log_density`` (H, W) is ``log p(r)`` at each cell's distance, ``off_grid``
    its value at the cap, ``missing`` the term of a reading without an end
    point (NaN in ``readings`` (N, B)). End points are placed exactly as
    :func:`_endpoint_distances` places them, so each term has the bits numpy's
    ``log p`` of that function's distance has.
    """
    height, width = log_density.shape
    inv_res = 1.0 / resolution
    for n in range(poses.shape[0]):
        x = poses[n, 0]
        y = poses[n, 1]
        for b in range(beam_angles.shape[0]):
            r = readings[n, b]
            if r != r:
                out[n, b] = missing
                continue
            gx, gy, _, _ = _end_point(x, y, poses[n, 2] + beam_angles[b], r, x0, y0, inv_res)
            if gx < 0.0 or gy < 0.0 or gx >= width or gy >= height:
                out[n, b] = off_grid
            else:
                out[n, b] = log_density[int(gy), int(gx)]


def _checked_poses(poses: np.ndarray) -> np.ndarray:
    """``poses`` as a contiguous float (N, 3) array."""
    checked = np.ascontiguousarray(np.atleast_2d(np.asarray(poses, dtype=float)))
    if checked.ndim != 2 or checked.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3), got {np.shape(poses)}")
    return checked


@dataclass(frozen=True, eq=False)
class LikelihoodFieldModel:
    """amcl's likelihood field on one grid and lidar (see the module docstring).

    Parameters
    ----------
    grid : OccupancyGrid
        The estimators' map.
    lidar : Lidar
        Beam angles, range limits and ``max_beams``.
    z_hit, z_rand, z_max : float
        Mixture weights in [0, 1] (amcl's ``laser_z_*``).
    sigma_hit : float
        Standard deviation of the hit Gaussian on the end point's distance (m).
    laser_likelihood_max_dist : float
        Cap on the distance field (m).
    interpolation : {"nearest", "bilinear"}
        How ``d`` is read at an end point.

    Raises
    ------
    ValueError
        Naming the field and its value.
    """

    grid: OccupancyGrid
    lidar: Lidar
    z_hit: float = 0.95
    z_rand: float = 0.05
    z_max: float = 0.05
    sigma_hit: float = 0.2
    laser_likelihood_max_dist: float = 2.0
    interpolation: str = "nearest"

    def __post_init__(self) -> None:
        if not isinstance(self.grid, OccupancyGrid):
            raise ValueError(f"likelihood_field.grid must be an OccupancyGrid, got {self.grid!r}")
        if not isinstance(self.lidar, Lidar):
            raise ValueError(f"likelihood_field.lidar must be a Lidar, got {self.lidar!r}")
        for name in ("z_hit", "z_rand", "z_max"):
            require_probability(f"likelihood_field.{name}", getattr(self, name))
        if self.z_hit + self.z_rand <= 0:
            raise ValueError("likelihood_field.z_hit + z_rand must be > 0")
        require_positive("likelihood_field.sigma_hit", self.sigma_hit)
        require_non_negative("likelihood_field.laser_likelihood_max_dist", self.laser_likelihood_max_dist)
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(
                f"likelihood_field.interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}"
            )

    @cached_property
    def field(self) -> np.ndarray:
        """The capped distance field (H, W) (m), computed once."""
        field = np.ascontiguousarray(self.grid.obstacle_distance(self.laser_likelihood_max_dist))
        field.setflags(write=False)
        return field

    @cached_property
    def beams(self) -> np.ndarray:
        """Indices of the beams the model scores (amcl's ``max_beams`` subsampling), shape (B',)."""
        return self.lidar.estimator_indices()

    @property
    def beam_angles(self) -> np.ndarray:
        """Angles of the scored beams, shape (B',)."""
        return self.lidar.angles[self.beams]

    @cached_property
    def _log_densities(self) -> tuple[np.ndarray, float, float]:
        """``log p`` at every cell's distance (H, W), at the cap (off the grid), and of a missing reading.

        Computed once with the same numpy operations :meth:`log_likelihood`
        would apply beam by beam, so reading a cell gives the same bits.
        """
        _, density = self._beam_terms(np.append(self.field.ravel(), float(self.laser_likelihood_max_dist)))
        with np.errstate(divide="ignore"):
            log_density = np.log(density)
        missing = math.log(self.z_max) if self.z_max > 0 else -math.inf
        cells = log_density[:-1].reshape(self.field.shape)
        cells.setflags(write=False)
        return cells, float(log_density[-1]), missing

    def _usable(self, readings: np.ndarray, count: int) -> np.ndarray:
        """The scored beams' readings broadcast to (N, B') (read-only), NaN where a reading has no end point."""
        readings = np.asarray(readings, dtype=float)
        if readings.shape[-1] != self.lidar.beam_count:
            raise ValueError(
                f"readings must have {self.lidar.beam_count} beams (the lidar's), got shape {readings.shape}"
            )
        chosen = readings[..., self.beams]
        with np.errstate(invalid="ignore"):
            usable = np.isfinite(chosen) & (chosen >= self.lidar.range_min) & (chosen < self.lidar.range_max)
        return np.broadcast_to(np.where(usable, chosen, np.nan), (count, self.beams.size))

    def distances(
        self, poses: np.ndarray, readings: np.ndarray, jacobian: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Distance from each scored beam's end point to the nearest obstacle.

        Parameters
        ----------
        poses : array_like, shape (N, 3)
        readings : array_like, shape (B,) or (N, B)
            A full scan (all the lidar's beams).
        jacobian : bool
            Also return ``d distance / d (x, y, theta)``; needs ``interpolation="bilinear"``.

        Returns
        -------
        distances : numpy.ndarray, shape (N, B')
            NaN for readings without an end point.
        jacobian : numpy.ndarray, shape (N, B', 3), if asked
        """
        out, derivatives = self._distances(poses, readings, jacobian)
        return (out, derivatives) if jacobian else out

    def _distances(self, poses: np.ndarray, readings: np.ndarray, jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        if jacobian and self.interpolation != "bilinear":
            raise ValueError("the distance field is piecewise constant with interpolation='nearest'; use 'bilinear'")
        poses = _checked_poses(poses)
        usable = np.ascontiguousarray(self._usable(readings, poses.shape[0]))
        out = np.empty(usable.shape)
        derivatives = np.zeros((*usable.shape, 3) if jacobian else (0, 0, 3))
        grid = self.grid
        _endpoint_distances(
            poses,
            read_only(usable),
            np.ascontiguousarray(self.beam_angles),
            self.field,
            grid.origin[0],
            grid.origin[1],
            grid.resolution,
            float(self.laser_likelihood_max_dist),
            self.interpolation == "bilinear",
            out,
            derivatives,
        )
        return out, derivatives

    def _beam_terms(self, distances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        hit = self.z_hit * np.exp(-(distances**2) / (2 * self.sigma_hit**2))
        return hit, hit + self.z_rand / self.lidar.range_max

    def log_likelihood(self, poses: np.ndarray, readings: np.ndarray) -> np.ndarray:
        """Log-likelihood of one scan from each pose, shape (N,) (see the module docstring)."""
        if self.interpolation == "nearest":
            # amcl's reading: ``log p`` depends on the cell alone, so it is looked up, not recomputed per beam.
            poses = _checked_poses(poses)
            cells, off_grid, missing = self._log_densities
            usable = self._usable(readings, poses.shape[0])
            per_beam = np.empty(usable.shape)
            _nearest_log_densities(
                poses,
                read_only(np.ascontiguousarray(usable)),
                np.ascontiguousarray(self.beam_angles),
                cells,
                self.grid.origin[0],
                self.grid.origin[1],
                self.grid.resolution,
                off_grid,
                missing,
                per_beam,
            )
            return per_beam.sum(axis=1)
        distances, _ = self._distances(poses, readings, jacobian=False)
        _, density = self._beam_terms(distances)
        with np.errstate(divide="ignore"):
            missing = math.log(self.z_max) if self.z_max > 0 else -math.inf
            per_beam = np.where(np.isnan(distances), missing, np.log(np.where(np.isnan(distances), 1.0, density)))
        return per_beam.sum(axis=1)

    def gradient(self, poses: np.ndarray, readings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Log-likelihood (N,) and its gradient with respect to ``(x, y, theta)`` (N, 3); bilinear only."""
        distances, d_distance = self._distances(poses, readings, jacobian=True)
        hit, density = self._beam_terms(np.nan_to_num(distances))
        # d log p / d distance = -(hit / p) distance / sigma^2; beams without an end point contribute nothing.
        slope = np.where(np.isnan(distances), 0.0, -hit / density * np.nan_to_num(distances) / self.sigma_hit**2)
        with np.errstate(divide="ignore"):
            missing = math.log(self.z_max) if self.z_max > 0 else -math.inf
            per_beam = np.where(np.isnan(distances), missing, np.log(density))
        return per_beam.sum(axis=1), np.einsum("nb,nbk->nk", slope, d_distance)
