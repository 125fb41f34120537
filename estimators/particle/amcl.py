"""``amcl``: ROS amcl (``pf.c``, ``amcl_node.cpp``, ``amcl_odom.cpp``, ``amcl_laser.cpp``) with amcl's parameters.

Every parameter of ROS 1 amcl and nav2 amcl that applies to a planar robot
has its ROS name, its ROS meaning and nav2's (Jazzy's) default; ROS 1's other
spellings and defaults are in :mod:`~filter_zoo.estimators.particle.amcl_params`,
which also reads ROS parameter files (``amcl:params=nav2_params.yaml``). A
scan is processed as amcl's ``laserReceived`` does:

1. **When to update.** The reported odometry ``(u, w, dt)`` is integrated
   along exact arcs into an odometry pose. The first scan after ``reset``
   updates the filter without a motion update; a later one only when the
   odometry has moved by more than ``update_min_d`` along the odometry
   frame's x *or* y axis, or turned by more than ``update_min_a`` since the
   last update (strict ``>``, per axis, as amcl); otherwise nothing happens
   to the particles. A negative threshold updates on every scan.
2. **Motion** (``odom_model_type``): the whole odometry increment since the
   last update, in the last update's odometry frame, through amcl's
   ``diff`` / ``omni`` model or its ``-corrected`` form with
   ``odom_alpha1..5``
   (:class:`~filter_zoo.estimators.models.OdometryMotionModel`).
3. **Sensor** (``laser_model_type``): the weights are multiplied by amcl's
   ``likelihood_field``, ``beam`` or ``likelihood_field_prob`` score
   (:class:`~filter_zoo.world.sensors.amcl_laser.AmclLaserModel`) of the
   scan, subsampled to ``laser_max_beams``, within ``laser_min_range`` /
   ``laser_max_range``; ``laser_max_beams < 2`` makes no sensor update.
4. **Recovery** (augmented MCL, ``pf_update_sensor``): with ``w_avg`` the
   mean over the particles of their weight times the scan likelihood,
   ``w_slow += recovery_alpha_slow (w_avg - w_slow)`` and the same for
   ``w_fast`` (both start at the first ``w_avg`` after a reset or an
   injection). With both alphas 0, the default, nothing is ever injected.
5. **Resampling**, on every ``resample_interval``-th update (weights multiply
   in between): with ``selective_resampling`` (ROS 1) only while the
   effective sample size is at most half the set; otherwise each new
   particle is a uniform valid pose with probability
   ``max(0, 1 - w_fast / w_slow)`` (then both averages restart) and else a
   multinomial copy, and particles are added until their count exceeds
   amcl's KLD bound (:func:`~filter_zoo.estimators.particle.kld.kld_bound`)
   for the 0.5 m x 0.5 m x 10 degree bins they fill, clamped to
   ``[min_particles, max_particles]``, with ``z = kld_z`` itself (0.99 is
   about 84 % confidence, not 99 %).

Between updates the particles (and so ``particles`` and the estimate) are
carried on by the odometry since the last update, without noise, as amcl's
``map -> odom`` transform carries the robot. The estimate is the weighted
mean and covariance of the whole set (the interface's; amcl publishes its
heaviest cluster's mean). The initial set has ``max_particles`` particles drawn
from the prior ``reset`` is given (amcl's ``initialpose``), or from
``initial_pose_*`` / ``initial_cov_*`` with ``set_initial_pose``.

Beyond amcl, the set is regularised while the belief is narrow (position
spread at most 0.5 m): a resampled set moves by the regularisation kernel
before its next motion update, and a scan that would collapse the set is
applied by progressive correction
(:class:`~filter_zoo.estimators.particle.base.RegularisedParticleEstimator`;
``progressive_ess=0, regularise=False`` switches both off).

filter-zoo's own knobs have names of their own: ``kld_confidence`` (z as the
quantile of a confidence), ``recovery_mean`` (Thrun's mean likelihood instead
of amcl's per-particle mean), ``bin_size``, and the value ``"model"`` of
``laser_model_type`` / ``odom_model_type`` (the estimator's
:class:`~filter_zoo.estimators.models.model.Model` scores scans and moves
particles, step by step, as every other estimator does). The two
likelihood-field types read an occupancy grid's distance field, as amcl reads
its map's; on any other map (the assignment's arena, polygon maps) they
score with the Model's measurement model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from scipy import stats

from filter_zoo.estimators.interface import Estimate, Particles
from filter_zoo.estimators.models.measurement import MeasurementModel
from filter_zoo.estimators.models.motion import ODOMETRY_MODEL_TYPES, OdometryMotionModel
from filter_zoo.estimators.parameters import MAX_PARTICLES, Boolean, Interval, Options, Vector, param
from filter_zoo.estimators.particle.amcl_params import canonical_amcl_params
from filter_zoo.estimators.particle.base import POSITION_LIMIT, RegularisedParticleEstimator, poses_within
from filter_zoo.estimators.particle.kld import kld_bound, kld_count, occupied_bins
from filter_zoo.estimators.particle.resampling import effective_sample_size, multinomial
from filter_zoo.estimators.priors import Prior
from filter_zoo.estimators.statistics import weighted_pose_moments
from filter_zoo.world.kinematics import unicycle_step, wrap_angle
from filter_zoo.world.maps.grid import OccupancyGrid
from filter_zoo.world.sensors.amcl_laser import (
    FIELD_MODEL_TYPES,
    LASER_MODEL_TYPES,
    AmclLaserModel,
    effective_range_limits,
)
from filter_zoo.world.sensors.lidar import MAX_BEAMS, Lidar

__all__ = ["AdaptiveMonteCarloLocalization", "kld_bound", "occupied_bins"]

#: amcl's convergence test (``pf_update_converged``): every particle within this of the mean in x and in y (m).
CONVERGENCE_DISTANCE = 0.5

_FINITE = Interval(float)
_NON_NEGATIVE = Interval(float, 0.0, None)
_UNIT = Interval(float, 0.0, 1.0)


def _smoothed(log_average: float, log_value: float, alpha: float) -> float:
    """``log(w + alpha (value - w))`` from ``log w`` and ``log value``: amcl's running average, in log space."""
    if alpha == 0.0:
        return log_average
    if alpha == 1.0:
        return log_value
    return float(np.logaddexp(math.log1p(-alpha) + log_average, math.log(alpha) + log_value))


class AdaptiveMonteCarloLocalization(RegularisedParticleEstimator):
    """ROS amcl with amcl's parameters, meanings and nav2's defaults (see the module docstring)."""

    description: ClassVar[str] = (
        "ROS amcl (nav2's defaults): update thresholds, amcl's odometry and laser models, KLD-sampling, recovery"
    )

    # ----------------------------------------------------------- particle filter (pf.c)
    min_particles: int = param(
        Interval(int, 1, MAX_PARTICLES), default=500, doc="Lower bound of the KLD particle count (ROS 1: 100)."
    )
    max_particles: int = param(
        Interval(int, 1, MAX_PARTICLES),
        default=2000,
        doc="Upper bound of the KLD particle count and the initial count; at least ``min_particles`` (ROS 1: 5000).",
    )
    kld_err: float = param(
        Interval(float, 0.0, None, closed="neither"),
        default=0.05,
        doc="KLD-sampling's error bound epsilon (nav2: ``pf_err``; ROS 1: 0.01).",
    )
    kld_z: float = param(
        _NON_NEGATIVE,
        default=0.99,
        doc="The standard normal quantile ``z`` in the KLD bound, used as z itself as amcl does (nav2: ``pf_z``); "
        "0.99 is about 84 % confidence, 99 % would be 2.33.",
    )
    kld_confidence: float | None = param(
        Options((None,)),
        Interval(float, 0.0, 1.0, closed="neither"),
        default=None,
        doc="filter-zoo's: when given, ``z = scipy.stats.norm.ppf(kld_confidence)`` replaces ``kld_z``.",
    )
    bin_size: tuple[float, float, float] = param(
        Vector(3, Interval(float, 0.0, None, closed="neither")),
        default=(0.5, 0.5, math.radians(10.0)),
        doc="filter-zoo's: the KLD histogram bin (m, m, rad); amcl's fixed 0.5 m x 0.5 m x 10 degrees.",
    )
    update_min_d: float = param(
        _FINITE,
        default=0.25,
        doc="Update when the odometry moved more than this along its x or y axis since the last update (m; "
        "ROS 1: 0.2); negative: every scan.",
    )
    update_min_a: float = param(
        _FINITE,
        default=0.2,
        doc="Update when the odometry turned more than this since the last update (rad; ROS 1: pi/6); "
        "negative: every scan.",
    )
    resample_interval: int = param(
        Interval(int, 1, None), default=1, doc="Resample at every n-th filter update (ROS 1: 2)."
    )
    selective_resampling: bool = param(
        Boolean(),
        default=False,
        doc="ROS 1's: resample only while the effective sample size is at most half the particles.",
    )
    recovery_alpha_slow: float = param(
        _UNIT, default=0.0, doc="Rate of the long-term likelihood average w_slow; 0 with 0 fast: no recovery."
    )
    recovery_alpha_fast: float = param(
        _UNIT,
        default=0.0,
        doc="Rate of the short-term likelihood average w_fast (ROS 1's node code: 0.001 slow, 0.1 fast).",
    )
    recovery_mean: str = param(
        Options(("amcl", "evidence")),
        default="amcl",
        doc="filter-zoo's: the likelihood the averages follow: amcl's mean over the particles of weight x "
        "likelihood, or ``evidence``, its sum (Thrun's, which does not drift when KLD changes the count).",
    )
    # ----------------------------------------------------------- odometry (amcl_odom.cpp)
    odom_model_type: str = param(
        Options((*ODOMETRY_MODEL_TYPES, "model")),
        default="diff-corrected",
        doc="amcl's odometry model (nav2: ``robot_model_type``, whose DifferentialMotionModel is diff-corrected "
        "and OmniMotionModel omni-corrected; ROS 1: diff); ``model``: the Model's motion model, every step.",
    )
    odom_alpha1: float = param(_NON_NEGATIVE, default=0.2, doc="Rotation noise from rotation (nav2: ``alpha1``).")
    odom_alpha2: float = param(_NON_NEGATIVE, default=0.2, doc="Rotation noise from translation (``alpha2``).")
    odom_alpha3: float = param(_NON_NEGATIVE, default=0.2, doc="Translation noise from translation (``alpha3``).")
    odom_alpha4: float = param(_NON_NEGATIVE, default=0.2, doc="Translation noise from rotation (``alpha4``).")
    odom_alpha5: float = param(_NON_NEGATIVE, default=0.2, doc="Strafe noise from translation, omni (``alpha5``).")
    # ----------------------------------------------------------- laser (amcl_laser.cpp)
    laser_model_type: str = param(
        Options((*LASER_MODEL_TYPES, "model")),
        default="likelihood_field",
        doc="amcl's laser model; ``model``: the Model's measurement model. The likelihood-field types need an "
        "occupancy grid and use the Model's measurement model on other maps.",
    )
    laser_max_beams: int = param(
        Interval(int, 0, MAX_BEAMS), default=60, doc="Readings used per scan (nav2: ``max_beams``; ROS 1: 30)."
    )
    laser_min_range: float = param(_FINITE, default=-1.0, doc="If > 0, raises the scan's range_min (m).")
    laser_max_range: float = param(_FINITE, default=100.0, doc="If > 0, lowers the scan's range_max (m; ROS 1: -1).")
    laser_z_hit: float = param(_NON_NEGATIVE, default=0.5, doc="Hit weight (nav2: ``z_hit``; ROS 1: 0.95).")
    laser_z_short: float = param(_NON_NEGATIVE, default=0.05, doc="Short weight, beam model (``z_short``; ROS 1: 0.1).")
    laser_z_max: float = param(_NON_NEGATIVE, default=0.05, doc="Max-range weight, beam model (``z_max``).")
    laser_z_rand: float = param(_NON_NEGATIVE, default=0.5, doc="Random weight (``z_rand``; ROS 1: 0.05).")
    laser_sigma_hit: float = param(
        Interval(float, 0.0, None, closed="neither"), default=0.2, doc="Hit standard deviation (m; ``sigma_hit``)."
    )
    laser_lambda_short: float = param(
        Interval(float, 0.0, None, closed="neither"), default=0.1, doc="Short decay, beam model (``lambda_short``)."
    )
    laser_likelihood_max_dist: float = param(_NON_NEGATIVE, default=2.0, doc="Distance field cap (m).")
    do_beamskip: bool = param(Boolean(), default=False, doc="Beam skipping, likelihood_field_prob only.")
    beam_skip_distance: float = param(
        _NON_NEGATIVE, default=0.5, doc="A beam agrees when its end point is this close to an obstacle (m)."
    )
    beam_skip_threshold: float = param(_UNIT, default=0.3, doc="Keep a beam agreed on by more than this share.")
    beam_skip_error_threshold: float = param(
        _UNIT, default=0.9, doc="Use every beam when at least this share of the max_beams slots is skipped."
    )
    # ----------------------------------------------------------- initial pose
    set_initial_pose: bool = param(
        Boolean(),
        default=False,
        doc="nav2's: start from ``initial_pose_*`` and ``initial_cov_*`` instead of the prior reset is given.",
    )
    initial_pose_x: float = param(_FINITE, default=0.0, doc="Initial mean x (m; nav2: ``initial_pose.x``).")
    initial_pose_y: float = param(_FINITE, default=0.0, doc="Initial mean y (m; nav2: ``initial_pose.y``).")
    initial_pose_a: float = param(_FINITE, default=0.0, doc="Initial mean heading (rad; nav2: ``initial_pose.yaw``).")
    initial_cov_xx: float = param(_NON_NEGATIVE, default=0.25, doc="Initial x variance (m^2; ROS 1's; nav2: 0).")
    initial_cov_yy: float = param(_NON_NEGATIVE, default=0.25, doc="Initial y variance (m^2).")
    initial_cov_aa: float = param(
        _NON_NEGATIVE, default=(math.pi / 12) ** 2, doc="Initial heading variance (rad^2; ROS 1: (pi/12)^2)."
    )

    @classmethod
    def _check_parameter_relations(cls, params: Mapping[str, Any]) -> None:
        if params["max_particles"] < params["min_particles"]:
            raise ValueError(
                f"max_particles must be >= min_particles ({params['min_particles']}), got {params['max_particles']}"
            )

    @classmethod
    def canonical_params(cls, params: Mapping[str, Any]) -> dict[str, Any]:
        """amcl's parameters under their canonical names: ROS 1 / nav2 spellings and ``params=FILE`` translated.

        See :func:`~filter_zoo.estimators.particle.amcl_params.canonical_amcl_params`.
        """
        declared = cls._declared_parameters or {}
        return canonical_amcl_params(params, {name: parameter.default for name, parameter in declared.items()})

    # ----------------------------------------------------------- state
    def _initial_count(self) -> int:
        return int(self.max_particles)

    def _reset(self, prior: Prior) -> None:
        self._z = float(self.kld_z if self.kld_confidence is None else stats.norm.ppf(self.kld_confidence))
        self._bin_size = np.asarray(self.bin_size, dtype=float)
        # log w_slow, log w_fast; None = restart from the next scan's mean likelihood (amcl's 0).
        self._log_slow: float | None = None
        self._log_fast: float | None = None
        self._odometry = np.zeros(3)  # the integrated reported odometry (amcl's odom -> base pose)
        self._reference: np.ndarray | None = None  # the odometry at the last update; None: not updated yet
        self._resample_count = 0
        self._converged = False
        self._laser = self._build_laser()
        self._motion = self._build_motion()
        super()._reset(prior)

    def _build_laser(self) -> AmclLaserModel | None:
        """amcl's laser model on the Model's map and scan, or None for the Model's measurement model."""
        kind = self.laser_model_type
        if kind == "model" or (kind in FIELD_MODEL_TYPES and not isinstance(self.model.arena, OccupancyGrid)):
            return None
        lidar = getattr(self.model.measurement_model, "lidar", None)
        if isinstance(lidar, Lidar):
            angles, scan_min, scan_max = lidar.angles, lidar.range_min, lidar.range_max
        else:
            angles, scan_min, scan_max = self.model.rangefinder.angles, 0.0, self.model.rangefinder.max_range
        range_min, range_max = effective_range_limits(scan_min, scan_max, self.laser_min_range, self.laser_max_range)
        return AmclLaserModel(
            self.model.arena,
            tuple(angles.tolist()),
            range_min,
            range_max,
            model_type=kind,
            max_beams=int(self.laser_max_beams),
            z_hit=self.laser_z_hit,
            z_short=self.laser_z_short,
            z_max=self.laser_z_max,
            z_rand=self.laser_z_rand,
            sigma_hit=self.laser_sigma_hit,
            lambda_short=self.laser_lambda_short,
            likelihood_max_dist=self.laser_likelihood_max_dist,
            do_beamskip=bool(self.do_beamskip),
            beam_skip_distance=self.beam_skip_distance,
            beam_skip_threshold=self.beam_skip_threshold,
            beam_skip_error_threshold=self.beam_skip_error_threshold,
        )

    def _build_motion(self) -> OdometryMotionModel | None:
        """amcl's odometry model, or None for the Model's motion model."""
        if self.odom_model_type == "model":
            return None
        alphas = (self.odom_alpha1, self.odom_alpha2, self.odom_alpha3, self.odom_alpha4, self.odom_alpha5)
        return OdometryMotionModel(*alphas, model_type=self.odom_model_type)

    def _likelihood_model(self) -> MeasurementModel:
        return self._laser if self._laser is not None else self.model.measurement_model

    def _draw_prior(self, count: int) -> np.ndarray:
        if not self.set_initial_pose:
            return super()._draw_prior(count)
        # amcl's pf_init: independent Gaussians around the pose (a zero variance puts every particle on it).
        mean = np.array([self.initial_pose_x, self.initial_pose_y, self.initial_pose_a])
        std = np.sqrt([self.initial_cov_xx, self.initial_cov_yy, self.initial_cov_aa])
        draws = mean + self.rng.standard_normal((count, 3)) * std
        draws[:, 2] = wrap_angle(draws[:, 2])
        return draws

    @property
    def injection_probability(self) -> float:
        """``max(0, 1 - w_fast / w_slow)``: the chance a resampled particle is a random pose (0 before a scan)."""
        if self._log_slow is None or self._log_fast is None or not math.isfinite(self._log_slow):
            return 0.0
        return max(0.0, 1.0 - math.exp(min(self._log_fast - self._log_slow, 0.0)))

    # ----------------------------------------------------------- motion
    def _motion_state(self) -> tuple:
        return (self.poses, self._odometry)

    def _restore_motion_state(self, state: tuple) -> None:
        self.poses, self._odometry = state

    def _motion_is_finite(self) -> bool:
        odometry = self._odometry
        return super()._motion_is_finite() and poses_within(odometry[None, :], POSITION_LIMIT)

    def _predict(self, u: float, w: float, dt: float) -> None:
        self._odometry = unicycle_step(self._odometry, u, w, dt)
        if self._motion is None:
            self._sample_motion(u, w, dt)

    def _increment(self) -> tuple[np.ndarray, np.ndarray]:
        """The odometry since the last update: in the odometry frame ``(dx, dy, dtheta)`` and in the last update's frame."""
        assert self._reference is not None
        change = self._odometry - self._reference
        change[2] = wrap_angle(change[2])
        cos, sin = math.cos(self._reference[2]), math.sin(self._reference[2])
        local = np.array([cos * change[0] + sin * change[1], -sin * change[0] + cos * change[1], change[2]])
        return change, local

    def _moved_enough(self, change: np.ndarray) -> bool:
        """amcl's update test: per axis of the odometry frame, strict ``>``."""
        return bool(
            abs(change[0]) > self.update_min_d
            or abs(change[1]) > self.update_min_d
            or abs(change[2]) > self.update_min_a
        )

    # ----------------------------------------------------------- update
    def _update(self, ranges: np.ndarray) -> None:
        if self._reference is None:  # the first scan after reset: a sensor update, no motion update
            self._resample_count = 0
        else:
            change, local = self._increment()
            if not self._moved_enough(change):
                self.counters["skipped_updates"] += 1
                return
            if self._motion is not None:
                self._diversify()
                moved = self._motion.sample_increment(self.poses, local, self.rng)
                if poses_within(moved, POSITION_LIMIT):
                    self.poses = moved
                else:
                    self.counters["failed_steps"] += 1
        self._sense(ranges)
        self._reference = self._odometry.copy()
        self._resample_count += 1
        if self._resample_count % self.resample_interval == 0:
            self._resample()

    def _scan_log_likelihood(self, ranges: np.ndarray, poses: np.ndarray | None = None) -> np.ndarray:
        laser = self._laser
        if laser is not None and laser.skips_beams and self._converged:
            # Beam skipping decides from the whole set at once, so it is not split into blocks.
            poses = self.poses if poses is None else poses
            return laser.skipping_log_likelihood(poses, ranges) + self._map_log_prior(poses)
        return super()._scan_log_likelihood(ranges, poses)

    def _sense(self, ranges: np.ndarray) -> None:
        if self._laser is not None and not self._laser.active:
            return  # amcl: laser_max_beams < 2 makes no sensor update
        count = self.particle_total
        log_evidence = self._weigh(ranges)
        per_particle = self.recovery_mean == "amcl"
        self._track_likelihood(log_evidence - math.log(count) if per_particle else log_evidence)

    def _track_likelihood(self, log_mean: float) -> None:
        """``w <- w + alpha (w_avg - w)`` for both averages, in log space (likelihoods span many magnitudes)."""
        if not math.isfinite(log_mean):
            return  # a recovery already re-drew the set; nothing meaningful to average
        if self._log_slow is None or self._log_fast is None:
            self._log_slow = self._log_fast = log_mean
            return
        self._log_slow = _smoothed(self._log_slow, log_mean, self.recovery_alpha_slow)
        self._log_fast = _smoothed(self._log_fast, log_mean, self.recovery_alpha_fast)

    def _resample(self) -> None:
        if self.selective_resampling and effective_sample_size(self._current_weights()) > 0.5 * self.particle_total:
            self.counters["selective_skips"] += 1
            return
        injection = self.injection_probability
        candidates = int(self.max_particles)
        poses = self.poses[multinomial(self.weights, self.rng, candidates)]
        injected = None
        if injection > 0:
            injected = self.rng.random(candidates) < injection
            poses[injected] = self.model.arena.sample_valid(int(injected.sum()), self.rng)
            self._log_slow = self._log_fast = None
        count = self._kld_count(poses)
        if injected is not None:
            self.counters["injected"] += int(injected[:count].sum())
        self.counters["resamples"] += 1
        self._set_particles(poses[:count])
        if self._laser is not None and self._laser.skips_beams:
            spread = np.abs(self.poses[:, :2] - self.poses[:, :2].mean(axis=0))
            self._converged = bool(np.all(spread <= CONVERGENCE_DISTANCE))

    def _kld_count(self, poses: np.ndarray) -> int:
        """How many of the candidate ``poses`` (in draw order) KLD-sampling keeps."""
        return kld_count(poses, self._bin_size, self.kld_err, self._z, self.min_particles, self.max_particles)

    # ----------------------------------------------------------- outputs
    def _current_poses(self) -> np.ndarray:
        """The particles carried on by the odometry since the last update, as amcl's map -> odom transform does.

        Each pose is composed with the increment (``x + R(theta) (dx, dy)``,
        ``theta + dtheta``); with the Model's motion (moved every step) or
        before the first update, the particles themselves.
        """
        if self._motion is None or self._reference is None:
            return self.poses
        _, (dx, dy, dtheta) = self._increment()
        if dx == 0.0 and dy == 0.0 and dtheta == 0.0:
            return self.poses
        cos, sin = np.cos(self.poses[:, 2]), np.sin(self.poses[:, 2])
        moved = np.empty_like(self.poses)
        moved[:, 0] = self.poses[:, 0] + cos * dx - sin * dy
        moved[:, 1] = self.poses[:, 1] + sin * dx + cos * dy
        moved[:, 2] = wrap_angle(self.poses[:, 2] + dtheta)
        return moved

    @property
    def particles(self) -> Particles | None:
        """Copies of the current particles (:meth:`_current_poses`) and their normalised weights."""
        if not getattr(self, "_ready", False):
            return None
        return Particles(self._current_poses().copy(), self.weights)

    def _estimate(self) -> Estimate:
        mean, cov = weighted_pose_moments(self._current_poses(), self._current_weights())
        return Estimate(mean, cov)
