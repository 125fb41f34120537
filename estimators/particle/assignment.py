"""``pf-seed``: the reference assignment's particle filter (Exercise 3, parts (b)-(h)), as the assignment ran it.

What it does, part by part, and where this implementation had to choose:

(b) Particles start uniformly over the valid poses (inside the walls, clear of
    the cylinders). A Gaussian prior is also accepted (its draws, which may be
    invalid and then get zero weight at the first scan).

(c) Motion: the reported step ``(u dt, w dt)`` is turned into the world frame
    with one heading shared by every particle, chosen by ``heading_source``:

    * ``"truth"`` (the default): the robot's *true* heading at the start of
      the step, as the assignment's filter read ``theta_true`` from the odom
      topic of a simulator whose odometry was the robot's exact pose. This
      leaks ground truth into the estimator, exactly as the assignment's
      filter did; it is the default because this estimator exists to
      reproduce the assignment's experiment under the assignment's own
      conditions. The trial runner supplies the heading from the recording as
      ``predict(u, w, dt, truth_heading=...)`` to every estimator whose
      :attr:`wants_truth_heading` is true. A predict without it (a plain
      interface call) dead-reckons from the last heading given, counted in
      ``counters["missing_truth_headings"]``.
    * ``"odometry"``: the dead-reckoned odometry heading, started at the
      heading the odometry frame really has: the robot's true start heading
      (the first ``truth_heading`` given; the assignment's robot starts at
      the origin of its odometry frame), then integrating the reported
      ``w dt``, drift included. Only the start heading is leaked. Without any
      ``truth_heading`` it starts at the Gaussian prior's mean heading, or 0
      for a uniform prior.
    * ``"particle"``: each particle's own heading (exact unicycle arc), which
      leaks nothing and is the standard sample motion model.

    Frames: the assignment writes ``x += dx sin(theta)``, ``y += dx cos(theta)``
    (``dx = u dt``), i.e. its heading is measured from the +y axis and is
    positive clockwise (a compass bearing), and its ``theta += w dt`` makes
    ``w`` clockwise-positive too. This package measures ``theta`` from +x,
    counter-clockwise, with the same ``x, y``; the two are related by
    ``theta_assignment = pi/2 - theta`` and ``w_assignment = -w``, and the
    assignment's update is then exactly ``x += dx cos(theta)``,
    ``y += dx sin(theta)``, ``theta += w dt``: a straight step along the
    heading at the start of the step, which is what ``"truth"`` and
    ``"odometry"`` apply.
    Noise: independent zero-mean Gaussians ``e1, e2`` on x and y and ``e3`` on
    the heading with standard deviations ``motion_noise * |u|`` and
    ``motion_noise * |w|`` (the assignment's 10 %, raised to 30 % in part (g),
    the default). The assignment states them per step in units of speed; this
    implementation reads them as rates, so a step's standard deviation is
    ``(motion_noise * |u| + speed_floor) * dt`` (m) and
    ``(motion_noise * |w| + turn_floor) * dt`` (rad), independent of the
    control period. The floors are the model's assumed odometry floors, so a
    robot at rest still has a little noise.

(e) Weight = product of per-beam Gaussian likelihoods with standard deviation
    ``sigma``, computed afresh at every scan (the assignment *sets* the weight
    to the likelihood; it does not accumulate). ``inf`` readings are scored
    as max range. Invalid particles get weight zero, "so they are removed in
    the re-sampling step": every zero-weight particle is replaced at every
    update. Resampling rule: with normalised weights of mean ``mu`` (= 1/N)
    and standard deviation ``s``, every particle with weight
    ``< mu - eta * s`` is also replaced, each by a copy of a surviving
    particle drawn in proportion to weight (see :func:`replace_unlikely`).
    When ``mu - eta * s <= 0`` no positive weight is below it, so only the
    invalid particles are replaced: that happens exactly when the effective
    sample size is at most ``N eta^2 / (1 + eta^2)`` (``N/5`` for eta = 0.5).
    This is the assignment's rule taken literally, not an exception added
    here; the assignment gives no other rule for that case.

(h) The assignment's proposed fix for the collapse near obstacles:
    ``soft_validity`` is the probability with which an invalid particle is
    merely penalised (weight multiplied by ``invalid_penalty``) instead of
    zeroed (and then removed). Default 0 (off), so the default filter is the
    assignment's own.

Defaults from the course material: ``particle_count=50`` (the course
skeleton's ``num_particles = 50``; the assignment gives no count) and
``sigma=0.8`` m (the skeleton's per-beam ``sigma = .8``); ``motion_noise=0.3``
and ``eta=0.5`` are the assignment's part (g) choices. Measured success rates
are in the README, not here (they go stale).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from filter_zoo.estimators.models import MeasurementModel, with_gaussian_spread
from filter_zoo.estimators.parameters import MAX_PARTICLES, Interval, Options, param
from filter_zoo.estimators.particle.base import ParticleEstimator
from filter_zoo.estimators.particle.resampling import multinomial
from filter_zoo.estimators.priors import GaussianPrior, Prior
from filter_zoo.world.kinematics import wrap_angle

HEADING_SOURCES = ("truth", "odometry", "particle")


def replacement_threshold(weights: np.ndarray, eta: float) -> float:
    """``mean(w) - eta * std(w)`` of normalised weights (population standard deviation)."""
    return float(weights.mean() - eta * weights.std())


def replace_unlikely(
    poses: np.ndarray, weights: np.ndarray, eta: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The assignment's resampling step: replace the invalid particles and every one below ``mean - eta * std``.

    Invalid particles are those of weight exactly zero; they are replaced
    whatever the threshold. Each replaced particle becomes a copy of one of
    the other (surviving) particles, drawn multinomially in proportion to
    weight. The copies share the weight the replaced particles held, equally,
    so the weights still sum to one and the copies count as much as what they
    replaced.

    Parameters
    ----------
    poses : numpy.ndarray, shape (N, 3)
    weights : numpy.ndarray, shape (N,)
        Normalised, with at least one positive weight.
    eta : float
        Threshold in standard deviations below the mean.
    rng : numpy.random.Generator

    The threshold is <= 0, and only zero weights are replaced, exactly when
    the effective sample size ``1 / sum(w^2)`` is at most
    ``N eta^2 / (1 + eta^2)`` (N/5 for eta = 0.5), since
    ``var(w) = 1/(N ESS) - 1/N^2``.

    Returns
    -------
    poses : numpy.ndarray, shape (N, 3)
        A new array (the input is not modified).
    weights : numpy.ndarray, shape (N,)
        New normalised weights.
    replaced : numpy.ndarray of bool, shape (N,)
        Which particles were replaced.
    """
    invalid = weights == 0.0
    replaced = invalid | (weights < replacement_threshold(weights, eta))
    if replaced.all():
        # Only round-off can put every positive weight below the mean (equal weights): keep those.
        replaced = invalid
    poses = poses.copy()
    weights = weights.copy()
    count = int(replaced.sum())
    if count:
        # The heaviest particle is never below the mean, so survivors exist.
        sources = multinomial(np.where(replaced, 0.0, weights), rng, count)
        poses[replaced] = poses[sources]
        weights[replaced] = weights[replaced].sum() / count
    return poses, weights, replaced


def straight_step(poses: np.ndarray, heading: float, u: float, w: float, dt: float) -> np.ndarray:
    """The assignment's part (c) update with a shared heading: ``x += u dt cos(heading)``, ``y += u dt sin(heading)``.

    ``theta += w dt`` for every particle. In the assignment's own frame
    (heading from +y, clockwise) the same step reads ``x += dx sin``,
    ``y += dx cos`` (see the module docstring).

    Parameters
    ----------
    poses : numpy.ndarray, shape (N, 3)
    heading : float
        The shared heading in this package's frame (rad, from +x, anticlockwise).

    Returns
    -------
    numpy.ndarray, shape (N, 3), a new array (headings not wrapped).
    """
    distance = u * dt
    return poses + np.array([distance * math.cos(heading), distance * math.sin(heading), w * dt])


class AssignmentParticleFilter(ParticleEstimator):
    """The assignment's particle filter (see the module docstring for every choice).

    From ``model`` it uses the map; the measurement model with the Gaussian
    width ``sigma`` put in (the beam model's range noise, or a likelihood
    field's ``sigma_hit``; a user's model with neither is used as it is and
    ``diagnostics()["sigma_not_applied"]`` is 1); the motion model's
    noise-free ``propagate``, for the ``"particle"`` heading source; and the
    odometry floors.
    """

    description: ClassVar[str] = (
        "The assignment's particle filter: moves by the robot's true heading (as the assignment did), "
        "mean - eta*std resampling"
    )

    particle_count: int = param(
        Interval(int, 1, MAX_PARTICLES), default=50, doc="Number of particles; the course skeleton's ``num_particles``."
    )
    motion_noise: float = param(
        Interval(float, 0.0, None),
        default=0.3,
        doc="Noise standard deviation as a fraction of ``|u|`` and ``|w|``; the assignment's part (g).",
    )
    heading_source: str = param(
        Options(HEADING_SOURCES),
        default="truth",
        doc="Which heading turns each step into the world frame: the robot's true heading (the assignment's "
        "part (c); leaks ground truth), the dead-reckoned odometry heading from the true start heading, or each "
        "particle's own.",
    )
    sigma: float = param(
        Interval(float, 0.0, None, closed="neither"),
        default=0.8,
        doc="Per-beam Gaussian likelihood standard deviation (m); the course skeleton's ``sigma``.",
    )
    eta: float = param(
        Interval(float, 0.0, None),
        default=0.5,
        doc="Resampling threshold in standard deviations; the assignment's part (g).",
    )
    soft_validity: float = param(
        Interval(float, 0.0, 1.0),
        default=0.0,
        doc="Probability that an invalid particle is penalised rather than zeroed (part (h)); 0 is off.",
    )
    # > 0: soft_validity = 0 is the way to zero invalid particles.
    invalid_penalty: float = param(
        Interval(float, 0.0, 1.0, closed="right"),
        default=0.1,
        doc="Factor multiplying a softly kept invalid particle's weight.",
    )

    @property
    def wants_truth_heading(self) -> bool:
        """Whether ``predict`` should be given ``truth_heading`` (the ``"truth"`` and ``"odometry"`` sources)."""
        return self.heading_source in ("truth", "odometry")

    # ----------------------------------------------------------- set-up
    def _initial_count(self) -> int:
        return int(self.particle_count)

    def _likelihood_model(self) -> MeasurementModel:
        # The model's measurement model with the assignment's Gaussian width; a user's
        # model without a Gaussian spread to set is used as it is (counted).
        substituted = with_gaussian_spread(self.model.measurement_model, float(self.sigma))
        if substituted is None:
            self.counters["sigma_not_applied"] = 1
            return self.model.measurement_model
        return substituted

    def _reset(self, prior: Prior) -> None:
        super()._reset(prior)
        # The shared heading that turns every step (part (c)): dead-reckoned between true headings.
        self._heading = float(prior.mean[2]) if isinstance(prior, GaussianPrior) else 0.0
        self._heading_anchored = False
        self._truth_heading: float | None = None

    @property
    def shared_heading(self) -> float:
        """The heading the next ``"truth"`` or ``"odometry"`` step turns by, without a new true heading (rad)."""
        return float(self._heading)

    # ----------------------------------------------------------- motion
    def predict(self, u: float, w: float, dt: float, *, truth_heading: float | None = None) -> None:
        """Propagate with reported odometry; ``truth_heading`` is the robot's true heading at the step's start (rad).

        Only the ``"truth"`` source uses it at every step and ``"odometry"``
        at its first; ``"particle"`` ignores it. The trial runner passes it
        when :attr:`wants_truth_heading` is true.
        """
        if truth_heading is not None:
            if (
                isinstance(truth_heading, bool)
                or np.shape(truth_heading) != ()
                or np.asarray(truth_heading).dtype.kind not in "iuf"
            ):
                raise ValueError(f"truth_heading must be a real scalar, got {truth_heading!r}")
            if not math.isfinite(float(truth_heading)):
                raise ValueError(f"truth_heading must be finite, got {truth_heading!r}")
            truth_heading = float(truth_heading)
        self._truth_heading = truth_heading
        try:
            super().predict(u, w, dt)
        finally:
            self._truth_heading = None

    def _motion_state(self) -> tuple:
        return (self.poses, self._heading, self._heading_anchored)

    def _restore_motion_state(self, state: tuple) -> None:
        self.poses, self._heading, self._heading_anchored = state

    def _step_heading(self) -> float:
        """The shared heading of this step, updating the dead-reckoning anchor from the true heading if given."""
        truth = self._truth_heading
        if self.heading_source == "truth":
            if truth is None:
                self.counters["missing_truth_headings"] += 1
                return self._heading
            return truth
        if truth is not None and not self._heading_anchored:
            self._heading_anchored = True
            return truth
        return self._heading

    def _predict(self, u: float, w: float, dt: float) -> None:
        count = self.particle_total
        floors = self.model.odometry
        position_std = (self.motion_noise * abs(u) + floors.speed_floor) * dt
        heading_std = (self.motion_noise * abs(w) + floors.turn_floor) * dt
        noise = self.rng.standard_normal((count, 3))
        noise[:, :2] *= position_std
        noise[:, 2] *= heading_std
        if self.heading_source == "particle":
            poses = self.model.motion_model.propagate(self.poses, u, w, dt) + noise
        else:
            heading = self._step_heading()
            poses = straight_step(self.poses, heading, u, w, dt) + noise
            self._heading = float(wrap_angle(heading + w * dt))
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
