"""``pf-seed``: the reference assignment's particle filter (Exercise 3, parts (b)-(h)), faithfully.

What it does, part by part, and where this implementation had to choose:

(b) Particles start uniformly over the valid poses (inside the walls, clear of
    the cylinders). A Gaussian prior is also accepted (its draws, which may be
    invalid and then get zero weight at the first scan).
(c) Motion: the reported step ``(u dt, w dt)`` is turned into the world frame
    with the *odometry's own* heading, not each particle's
    (``heading_source="odometry"``), exactly as the assignment does with its
    ``theta_true`` from the odom topic. Here the estimator only sees the
    reported odometry, so that heading is the odometry's dead-reckoned one: it
    starts at the Gaussian prior's mean heading, or at 0 for a uniform prior
    (no better guess exists), and drifts with the odometry noise. With a
    uniform prior every particle therefore moves in the same world direction
    whatever its own heading, which is the assignment's behaviour and the
    filter's main weakness; ``heading_source="particle"`` turns each
    particle's step by its own heading instead. (Measured from a uniform
    prior on default recordings, where the robot starts at heading 0 so the
    odometry heading starts right: the default ended within 0.2 m in 13/50
    runs, the particle heading in 0/30, since this filter's broad likelihood
    and weak resampling never pin down the heading.) The assignment writes
    ``x += dx sin(theta)``, ``y += dx cos(theta)``: the sine and cosine are
    swapped because of Webots' frame; this package uses the standard unicycle
    convention (``x += dx cos(theta)``, ``y += dx sin(theta)``, exact arc).
    Noise: independent zero-mean Gaussians ``e1, e2`` on x and y and ``e3`` on
    the heading with standard deviations ``motion_noise * |u|`` and
    ``motion_noise * |w|`` (the assignment's 10 %, later 30 %, the default).
    The assignment states them per step in units of speed; this
    implementation reads them as rates, so a step's standard deviation is
    ``(motion_noise * |u| + speed_floor) * dt`` (m) and
    ``(motion_noise * |w| + turn_floor) * dt`` (rad), independent of the
    control period. The floors are the model's assumed odometry floors, so a
    robot at rest still has a little noise. (The literal per-step reading is
    ``motion_noise / dt``, i.e. 3.0 at 10 Hz; it ended within 0.2 m in 2/30
    runs against the default's 13/50.)
(e) Weight = product of per-beam Gaussian likelihoods with standard deviation
    ``sigma`` (0.8 m, the course default), computed afresh at every scan (the
    assignment *sets* the weight to the likelihood; it does not accumulate).
    ``inf`` readings are scored as max range. Invalid particles get weight zero.
    Resampling rule: with normalised weights of mean ``mu`` (= 1/N) and
    standard deviation ``s``, every particle with weight ``< mu - eta * s`` is
    replaced by a copy of a particle drawn in proportion to weight (see
    :func:`replace_unlikely`). When ``mu - eta * s <= 0`` (weights so uneven
    that ``s >= mu / eta``, e.g. one particle holding most of the weight) no
    particle is below it and nothing is replaced, not even zero-weight ones: the
    rule switches itself off exactly when a filter most needs to resample.
    That happens whenever the effective sample size falls to ``N/5`` or below
    (for eta = 0.5), which a sharp likelihood or many particles make common:
    measured on a default recording at 10,000 particles, nothing was replaced
    in the first 100 steps.
(h) The assignment's proposed fix for the collapse near obstacles:
    ``soft_validity`` is the probability with which an invalid particle is
    merely penalised (weight multiplied by ``invalid_penalty``) instead of
    zeroed. Default 0 (off), so the default filter is the assignment's own;
    the report can switch it on (``soft_validity=0.5`` ended within 0.2 m in
    5/30 global-localisation runs: no better than off here).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from filter_zoo.estimators.model import Model
from filter_zoo.estimators.parameters import MAX_PARTICLES, Interval, Options
from filter_zoo.estimators.particle.base import ParticleEstimator
from filter_zoo.estimators.particle.resampling import multinomial
from filter_zoo.estimators.priors import GaussianPrior, Prior
from filter_zoo.world.kinematics import unicycle_step, wrap_angle
from filter_zoo.world.noise import GaussianRangeNoise
from filter_zoo.world.rangefinder import Rangefinder

HEADING_SOURCES = ("odometry", "particle")


def replacement_threshold(weights: np.ndarray, eta: float) -> float:
    """``mean(w) - eta * std(w)`` of normalised weights (population standard deviation)."""
    return float(weights.mean() - eta * weights.std())


def replace_unlikely(
    poses: np.ndarray, weights: np.ndarray, eta: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The assignment's resampling rule: replace every particle below ``mean - eta * std``.

    Each replaced particle becomes a copy of one of the other (surviving)
    particles, drawn multinomially in proportion to weight. The copies share the weight
    the replaced particles held, equally, so the weights still sum to one and
    the copies count as much as what they replaced.

    Parameters
    ----------
    poses : numpy.ndarray, shape (N, 3)
    weights : numpy.ndarray, shape (N,)
        Normalised.
    eta : float
        Threshold in standard deviations below the mean.
    rng : numpy.random.Generator

    The threshold is <= 0, and nothing is replaced, exactly when the
    effective sample size ``1 / sum(w^2)`` is at most ``N eta^2 / (1 + eta^2)``
    (N/5 for eta = 0.5), since ``var(w) = 1/(N ESS) - 1/N^2``.

    Returns
    -------
    poses : numpy.ndarray, shape (N, 3)
        A new array (the input is not modified).
    weights : numpy.ndarray, shape (N,)
        New normalised weights.
    replaced : numpy.ndarray of bool, shape (N,)
        Which particles were replaced; none when the threshold is <= 0.
    """
    replaced = weights < replacement_threshold(weights, eta)
    if replaced.all():
        # Only round-off can do this (equal weights whose computed mean exceeds each): keep them all.
        replaced[:] = False
    poses = poses.copy()
    weights = weights.copy()
    count = int(replaced.sum())
    if count:
        # The heaviest particle is never below the mean, so survivors exist.
        sources = multinomial(np.where(replaced, 0.0, weights), rng, count)
        poses[replaced] = poses[sources]
        weights[replaced] = weights[replaced].sum() / count
    return poses, weights, replaced


class SeedParticleFilter(ParticleEstimator):
    """The assignment's particle filter (see the module docstring for every choice).

    Parameters
    ----------
    model : Model
        Its arena and beam geometry are used; its range noise is not (the
        likelihood is Gaussian with ``sigma``), its odometry floors are.
    particle_count : int
        Number of particles; default 1000.
    motion_noise : float
        Noise standard deviation as a fraction of ``|u|`` and ``|w|``; 0.3.
    heading_source : {"odometry", "particle"}
        Whose heading turns each step into the world frame; ``"odometry"``
        (the assignment's part (c)) by default.
    sigma : float
        Per-beam Gaussian likelihood standard deviation (m); 0.8, the course default.
    eta : float
        Resampling threshold in standard deviations; 0.5 (the assignment's choice).
    soft_validity : float
        Probability in [0, 1] that an invalid particle is penalised rather than
        zeroed (part (h)); default 0 (off).
    invalid_penalty : float
        Factor in (0, 1] multiplying a softly kept invalid particle's weight; 0.1.
    """

    description: ClassVar[str] = "The assignment's particle filter: odometry-heading motion, mean - eta*std resampling"

    def __init__(
        self,
        model: Model,
        *,
        particle_count: int = 1000,
        motion_noise: float = 0.3,
        heading_source: str = "odometry",
        sigma: float = 0.8,
        eta: float = 0.5,
        soft_validity: float = 0.0,
        invalid_penalty: float = 0.1,
    ) -> None:
        super().__init__(model)
        self.particle_count = particle_count
        self.motion_noise = motion_noise
        self.heading_source = heading_source
        self.sigma = sigma
        self.eta = eta
        self.soft_validity = soft_validity
        self.invalid_penalty = invalid_penalty

    # ----------------------------------------------------------- set-up
    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        "particle_count": [Interval(int, 1, MAX_PARTICLES)],
        "motion_noise": [Interval(float, 0.0, None)],
        "heading_source": [Options(HEADING_SOURCES)],
        "sigma": [Interval(float, 0.0, None, closed="neither")],
        "eta": [Interval(float, 0.0, None)],
        "soft_validity": [Interval(float, 0.0, 1.0)],
        # > 0: soft_validity = 0 is the way to zero invalid particles.
        "invalid_penalty": [Interval(float, 0.0, 1.0, closed="right")],
    }

    def _initial_count(self) -> int:
        return int(self.particle_count)

    def _likelihood_rangefinder(self) -> Rangefinder:
        return dataclasses.replace(self.model.rangefinder, noise=GaussianRangeNoise(float(self.sigma)))

    def _reset(self, prior: Prior) -> None:
        super()._reset(prior)
        # The dead-reckoned odometry pose whose heading turns every step (part (c)).
        self._odometry_pose = np.zeros(3)
        if isinstance(prior, GaussianPrior):
            self._odometry_pose = prior.mean.copy()

    @property
    def odometry_heading(self) -> float:
        """The dead-reckoned heading used when ``heading_source="odometry"`` (rad)."""
        return float(self._odometry_pose[2])

    # ----------------------------------------------------------- motion
    def _predict(self, u: float, w: float, dt: float) -> None:
        count = self.particle_total
        floors = self.model.odometry
        position_std = (self.motion_noise * abs(u) + floors.speed_floor) * dt
        heading_std = (self.motion_noise * abs(w) + floors.turn_floor) * dt
        noise = self.rng.standard_normal((count, 3))
        noise[:, :2] *= position_std
        noise[:, 2] *= heading_std
        if self.heading_source == "odometry":
            moved = unicycle_step(self._odometry_pose, u, w, dt)
            step = moved - self._odometry_pose
            step[2] = w * dt
            self._odometry_pose = moved
            poses = self.poses + step + noise
        else:
            poses = unicycle_step(self.poses, u, w, dt) + noise
        poses[:, 2] = wrap_angle(poses[:, 2])
        self.poses = poses

    # ----------------------------------------------------------- measurement
    def _map_log_prior(self, poses: np.ndarray) -> np.ndarray:
        valid = self.model.arena.is_valid(poses)
        log_prior = np.where(valid, 0.0, -np.inf)
        if self.soft_validity > 0:
            kept = ~valid & (self.rng.random(len(poses)) < self.soft_validity)
            log_prior[kept] = math.log(self.invalid_penalty)
        return log_prior

    def _update(self, ranges: np.ndarray) -> None:
        # Weight = this scan's likelihood alone (assigned, not multiplied into the old weight).
        self._assign_log_weights(self._scan_log_likelihood(ranges), ranges)
        poses, weights, replaced = replace_unlikely(self.poses, self.weights, float(self.eta), self.rng)
        self.counters["replaced"] += int(replaced.sum())
        with np.errstate(divide="ignore"):
            self._set_particles(poses, np.log(weights))
