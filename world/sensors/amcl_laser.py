"""ROS amcl's three laser models with amcl's formulas (``amcl_laser.cpp``; nav2's ``sensors/laser/*.cpp``).

:class:`AmclLaserModel` scores a full scan from each particle as amcl's
``UpdateSensor`` does, so that amcl's ``laser_*`` parameters mean here what
they mean in ROS:

* **Preprocessing** (amcl's ``laserReceived``): the effective limits are the
  scan's, narrowed by ``laser_min_range`` / ``laser_max_range`` where those
  are > 0 (``range_max = min(scan.range_max, laser_max_range)``, ``range_min =
  max(scan.range_min, laser_min_range)``); a reading ``<= range_min`` becomes
  ``range_max`` (amcl has no notion of a minimum range); a reading above
  ``range_max`` is kept as it is (nav2; ROS 1 turns it into ``DBL_MAX``, which
  only the beam model would see, as a zero term instead of the Gaussian's).
* **Subsampling** (``laser_max_beams``): the beam and likelihood-field models
  visit readings ``0, step, 2 step, ...`` with the integer step
  ``(count - 1) // (max_beams - 1)`` (at least 1, so they may visit
  ``max_beams + 1``); ``likelihood_field_prob`` uses ``ceil(count / max_beams)``.
  ``max_beams < 2`` means no sensor update at all (:attr:`active` is false).
* ``likelihood_field``: a visited reading below ``range_max`` (and finite) has
  the end point ``e``; ``pz = z_hit exp(-d(e)^2 / (2 sigma_hit^2)) + z_rand /
  range_max`` with ``d`` the distance field (:meth:`OccupancyGrid.obstacle_distance
  <filter_zoo.world.maps.grid.OccupancyGrid.obstacle_distance>`, capped at
  ``laser_likelihood_max_dist``; the cap off the grid), and the scan scores
  ``p = 1 + sum pz^3``: amcl's ad-hoc aggregation, not a product.
* ``beam``: ``map_range`` is the map's ray cast, at most ``range_max``;
  ``z = obs - map_range``; ``pz = z_hit exp(-z^2 / (2 sigma_hit^2))``, plus
  ``z_short lambda_short exp(-lambda_short obs)`` if ``z < 0``, plus ``z_max``
  if ``obs == range_max`` exactly (a reading at or below ``range_min``), plus
  ``z_rand / range_max`` if ``obs < range_max``; ``p = 1 + sum pz^3``.
* ``likelihood_field_prob``: the likelihood field's ``pz`` multiplied over the
  readings (``p = prod pz``). With ``do_beamskip`` and a converged filter
  (:meth:`skipping_log_likelihood`) a beam is kept only when more than
  ``beam_skip_threshold`` of the particles see its end point within
  ``beam_skip_distance`` of an obstacle (on the grid); when at least
  ``beam_skip_error_threshold * max_beams`` of the ``max_beams`` slots are
  skipped (slots past the visited beams count as skipped, as in amcl), every
  beam is used.

Departures, each because amcl's own rule is a defect rather than a meaning of
a parameter: the distance field is read at the end point's own cell (amcl's
``MAP_GXWX`` rounds, which shifts its grid by half a cell); the beam model casts
with the map's exact caster instead of amcl's Bresenham walk (on a grid the
two agree to a cell); beam skipping's error case leaves out readings without
an end point, where amcl reads the stale or zero values of an earlier scan;
the beam model guards against amcl's endless loop when the scan has fewer
readings than ``max_beams``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from filter_zoo.world.compiling import read_only
from filter_zoo.world.maps.grid import OccupancyGrid
from filter_zoo.world.maps.protocol import Map, require_map
from filter_zoo.world.sensors.likelihood import _nearest_log_densities
from filter_zoo.world.validation import require_finite, require_non_negative, require_positive

#: amcl's ``laser_model_type`` values.
LASER_MODEL_TYPES = ("likelihood_field", "beam", "likelihood_field_prob")
#: The types that read the distance field of an occupancy grid.
FIELD_MODEL_TYPES = ("likelihood_field", "likelihood_field_prob")


def effective_range_limits(
    scan_range_min: float, scan_range_max: float, laser_min_range: float, laser_max_range: float
) -> tuple[float, float]:
    """amcl's ``(range_min, range_max)``: the scan's, narrowed by the ``laser_*`` overrides that are > 0."""
    range_max = min(scan_range_max, laser_max_range) if laser_max_range > 0 else scan_range_max
    range_min = max(scan_range_min, laser_min_range) if laser_min_range > 0 else scan_range_min
    return float(range_min), float(range_max)


def subsampled_beams(count: int, max_beams: int, model_type: str) -> np.ndarray:
    """The reading indices amcl's ``model_type`` visits in a scan of ``count`` readings, shape (B',)."""
    if max_beams < 2:
        return np.zeros(0, dtype=np.int64)
    if model_type == "likelihood_field_prob":
        step = max(math.ceil(count / max_beams), 1)
    else:
        step = max((count - 1) // (max_beams - 1), 1)
    return np.arange(0, count, step)


@dataclass(frozen=True, eq=False)
class AmclLaserModel:
    """One of amcl's laser models on a map and a scan's geometry (see the module docstring).

    Parameters
    ----------
    world_map : Map
        The estimators' map; the likelihood-field types need an
        :class:`~filter_zoo.world.maps.grid.OccupancyGrid`.
    angles : tuple of float
        Every reading's direction relative to the heading (rad), in reading order.
    range_min, range_max : float
        The effective limits (:func:`effective_range_limits`), ``0 <= range_min``, ``range_max > 0``.
    model_type : {"likelihood_field", "beam", "likelihood_field_prob"}
    max_beams : int
        amcl's ``laser_max_beams`` (>= 0).
    z_hit, z_short, z_max, z_rand, sigma_hit, lambda_short : float
        amcl's ``laser_z_*``, ``laser_sigma_hit`` (> 0), ``laser_lambda_short`` (> 0).
    likelihood_max_dist : float
        amcl's ``laser_likelihood_max_dist``: the distance field's cap (m).
    do_beamskip : bool
    beam_skip_distance, beam_skip_threshold, beam_skip_error_threshold : float

    Raises
    ------
    ValueError
        Naming the field and its value.
    """

    world_map: Map
    angles: tuple[float, ...]
    range_min: float
    range_max: float
    model_type: str = "likelihood_field"
    max_beams: int = 60
    z_hit: float = 0.5
    z_short: float = 0.05
    z_max: float = 0.05
    z_rand: float = 0.5
    sigma_hit: float = 0.2
    lambda_short: float = 0.1
    likelihood_max_dist: float = 2.0
    do_beamskip: bool = False
    beam_skip_distance: float = 0.5
    beam_skip_threshold: float = 0.3
    beam_skip_error_threshold: float = 0.9

    def __post_init__(self) -> None:
        require_map("amcl_laser.world_map", self.world_map)
        if self.model_type not in LASER_MODEL_TYPES:
            raise ValueError(f"amcl_laser.model_type must be one of {list(LASER_MODEL_TYPES)}, got {self.model_type!r}")
        if self.model_type in FIELD_MODEL_TYPES and not isinstance(self.world_map, OccupancyGrid):
            raise ValueError(
                f"amcl_laser.model_type={self.model_type!r} reads an occupancy grid's distance field, "
                f"got a {type(self.world_map).__name__}"
            )
        object.__setattr__(self, "angles", tuple(float(a) for a in self.angles))
        require_finite("amcl_laser.angles", self.angles)
        require_positive("amcl_laser.range_max", self.range_max)
        require_non_negative("amcl_laser.range_min", self.range_min)
        for name in ("z_hit", "z_short", "z_max", "z_rand", "likelihood_max_dist", "beam_skip_distance"):
            require_non_negative(f"amcl_laser.{name}", getattr(self, name))
        require_positive("amcl_laser.sigma_hit", self.sigma_hit)
        require_positive("amcl_laser.lambda_short", self.lambda_short)

    # ----------------------------------------------------------- geometry
    @cached_property
    def beams(self) -> np.ndarray:
        """The reading indices amcl visits (:func:`subsampled_beams`), shape (B',)."""
        return subsampled_beams(len(self.angles), int(self.max_beams), self.model_type)

    @cached_property
    def beam_angles(self) -> np.ndarray:
        """Their directions, shape (B',)."""
        return np.asarray(self.angles)[self.beams]

    @property
    def active(self) -> bool:
        """Whether the model updates at all (amcl: ``max_beams >= 2``)."""
        return int(self.max_beams) >= 2

    @property
    def skips_beams(self) -> bool:
        """Whether beam skipping is configured (it acts only once the filter has converged)."""
        return self.model_type == "likelihood_field_prob" and bool(self.do_beamskip)

    # ----------------------------------------------------------- the likelihood field's tables
    @cached_property
    def field(self) -> np.ndarray:
        """The capped distance field (H, W) (m)."""
        assert isinstance(self.world_map, OccupancyGrid)
        field = np.ascontiguousarray(self.world_map.obstacle_distance(self.likelihood_max_dist))
        field.setflags(write=False)
        return field

    def _hit(self, distances: np.ndarray) -> np.ndarray:
        """``pz`` of end points at ``distances`` (amcl's unnormalised Gaussian plus ``z_rand / range_max``)."""
        return self.z_hit * np.exp(-(distances**2) / (2 * self.sigma_hit**2)) + self.z_rand / self.range_max

    @cached_property
    def _tables(self) -> tuple[np.ndarray, float]:
        """Each cell's term (H, W) and the term off the grid: ``pz^3`` (likelihood_field) or ``log pz``."""
        terms = self._hit(np.append(self.field.ravel(), float(self.likelihood_max_dist)))
        if self.model_type == "likelihood_field":
            terms = terms**3
        else:
            with np.errstate(divide="ignore"):
                terms = np.log(terms)
        cells = np.ascontiguousarray(terms[:-1].reshape(self.field.shape))
        cells.setflags(write=False)
        return cells, float(terms[-1])

    # ----------------------------------------------------------- readings
    def _observed(self, readings: np.ndarray) -> np.ndarray:
        """The visited readings after amcl's preprocessing (readings <= range_min become range_max), (B',)."""
        readings = np.asarray(readings, dtype=float)
        if readings.shape[-1:] != (len(self.angles),):
            raise ValueError(f"readings must have {len(self.angles)} beams (the scan's), got shape {readings.shape}")
        chosen = readings[self.beams]
        with np.errstate(invalid="ignore"):
            return np.where(chosen <= self.range_min, self.range_max, chosen)

    def _end_points(self, observed: np.ndarray, count: int) -> np.ndarray:
        """(N, B') readings that have an end point (finite, below range_max), NaN for the others."""
        with np.errstate(invalid="ignore"):
            usable = np.isfinite(observed) & (observed < self.range_max)
        return np.ascontiguousarray(np.broadcast_to(np.where(usable, observed, np.nan), (count, observed.size)))

    def _field_terms(self, poses: np.ndarray, observed: np.ndarray) -> np.ndarray:
        """Each visited reading's table term (N, B'): 0 for readings without an end point."""
        grid = self.world_map
        assert isinstance(grid, OccupancyGrid)
        cells, off_grid = self._tables
        out = np.empty((poses.shape[0], self.beams.size))
        _nearest_log_densities(
            poses,
            read_only(np.ascontiguousarray(self._end_points(observed, poses.shape[0]))),
            np.ascontiguousarray(self.beam_angles),
            cells,
            grid.origin[0],
            grid.origin[1],
            grid.resolution,
            off_grid,
            0.0,
            out,
        )
        return out

    def _beam_terms(self, poses: np.ndarray, observed: np.ndarray) -> np.ndarray:
        """The beam model's ``pz`` (N, B')."""
        cast = self.world_map.cast(poses, self.beam_angles, self.range_max)
        map_range = np.minimum(cast, self.range_max)
        with np.errstate(invalid="ignore", over="ignore"):
            z = observed[None, :] - map_range
            pz = self.z_hit * np.exp(-(z * z) / (2 * self.sigma_hit**2))
            pz = pz + np.where(z < 0, self.z_short * self.lambda_short * np.exp(-self.lambda_short * observed), 0.0)
        pz = pz + np.where(observed == self.range_max, self.z_max, 0.0)
        return pz + np.where(observed < self.range_max, self.z_rand / self.range_max, 0.0)

    # ----------------------------------------------------------- scores
    def log_likelihood(self, poses: np.ndarray, readings: np.ndarray) -> np.ndarray:
        """``log p`` (N,) of a full scan (B,) from each pose (N, 3), without beam skipping.

        ``log(1 + sum pz^3)`` for ``likelihood_field`` and ``beam``, ``sum log pz``
        for ``likelihood_field_prob``; 0 for every pose when the model is not
        :attr:`active` (amcl makes no sensor update then).
        """
        poses = np.ascontiguousarray(np.atleast_2d(np.asarray(poses, dtype=float)))
        if not self.active:
            return np.zeros(poses.shape[0])
        observed = self._observed(readings)
        if self.model_type == "beam":
            return np.log1p(np.sum(self._beam_terms(poses, observed) ** 3, axis=1))
        terms = self._field_terms(poses, observed).sum(axis=1)
        return np.log1p(terms) if self.model_type == "likelihood_field" else terms

    def beam_agreement(self, poses: np.ndarray, readings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``log pz`` (N, B') of each visited reading (NaN without an end point) and whether it agrees (N, B').

        A reading agrees when its end point is on the grid and within
        ``beam_skip_distance`` of an obstacle (amcl's ``obs_count``).
        """
        grid = self.world_map
        assert isinstance(grid, OccupancyGrid)
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        readings_at = self._end_points(self._observed(readings), poses.shape[0])
        heading = poses[:, 2:3] + self.beam_angles[None, :]
        columns = (poses[:, 0:1] + readings_at * np.cos(heading) - grid.origin[0]) / grid.resolution
        rows = (poses[:, 1:2] + readings_at * np.sin(heading) - grid.origin[1]) / grid.resolution
        height, width = self.field.shape
        with np.errstate(invalid="ignore"):
            inside = (columns >= 0) & (rows >= 0) & (columns < width) & (rows < height)
        column_index = np.where(inside, columns, 0).astype(np.int64)
        row_index = np.where(inside, rows, 0).astype(np.int64)
        distance = np.where(inside, self.field[row_index, column_index], float(self.likelihood_max_dist))
        log_pz = np.where(np.isnan(readings_at), np.nan, np.log(self._hit(distance)))
        return log_pz, inside & (distance < self.beam_skip_distance)

    def skipping_log_likelihood(self, poses: np.ndarray, readings: np.ndarray) -> np.ndarray:
        """``sum log pz`` (N,) over the beams beam skipping keeps, decided over all of ``poses`` (the whole set).

        See the module docstring; amcl applies it only while the filter has converged.
        """
        log_pz, agree = self.beam_agreement(poses, readings)
        particles, slots = agree.shape[0], int(self.max_beams)
        counts = np.zeros(slots)
        counts[: agree.shape[1]] = agree.sum(axis=0)[:slots]
        kept = counts / particles > self.beam_skip_threshold
        error = np.count_nonzero(~kept) >= slots * self.beam_skip_error_threshold
        use = np.ones(agree.shape[1], dtype=bool) if error else kept[: agree.shape[1]]
        return np.nansum(np.where(use[None, :], log_pz, np.nan), axis=1)
