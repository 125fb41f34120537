"""The posterior Cramer-Rao lower bound: how accurate could any estimator be?

Tichavsky, Muravchik and Nehorai (1998), for a state with additive Gaussian
process noise, propagate the Fisher information ``J`` as::

    J_{k+1} = (Q_k + F_k J_k^-1 F_k^T)^-1 + E[H_{k+1}^T R^-1 H_{k+1}]

whose inverse bounds the mean square error matrix of every estimator. This
form needs no ``Q^-1``, which matters here: odometry noise enters through
``G`` (3x2), so ``Q = G M G^T`` is singular.

What goes in, for a scenario (all from the *true* world, never the model an
estimator assumes):

* ``F_k``, ``G_k`` from :func:`filter_zoo.world.kinematics.unicycle_jacobians` at the
  true pose and the executed ``(u, w)``; ``Q_k = G_k M G_k^T`` with ``M`` the
  true odometry noise covariance at that command.
* ``H`` from :meth:`filter_zoo.world.maps.arena.Arena.cast_jacobian` at the true pose, cast without
  a range limit, and per beam the information ``i(r)`` of one reading about
  its true range ``r`` *as the rangefinder reports it*
  (:meth:`~filter_zoo.world.sensors.noise.RangeNoise.censored_information`,
  :mod:`filter_zoo.world.sensors.censoring`): a reading beyond max range is
  "no return", and that is the observation "the range plus its noise exceeds
  max range", whose probability moves with the pose when the true range is
  near max range. Every filter here uses it (a particle scores a no-return
  beam as a max-range reading, the Gaussian filters leave out beams
  predicted near max range), so the bound counts it too: ``i(r)`` adds the
  Bernoulli information of "returned or not" to the returned readings' own,
  is the noise's plain information (``1 / sigma^2`` for a Gaussian,
  ``(dof + 1) / ((dof + 3) sigma^2)`` for a Student-t) well inside the range,
  and falls to 0 beyond it. Readings clipped at 0 are censored the same way.
  For the beam mixture, whose density is not regular, it is the hit
  component's complete-data information inside the range.
* ``J_0``: the prior's information plus the first scan's. A Gaussian prior
  gives ``cov^-1``. A uniform prior has no Fisher information (its density is
  discontinuous at the walls); we use the inverse of its moment-matched
  covariance (:meth:`filter_zoo.world.maps.arena.Arena.uniform_moments`), the least
  informative choice with that spread. A kidnap restarts the recursion there
  the same way, since the teleport is not part of the motion model.

The expectation over trajectories. The recursion runs along each trial's
true trajectory and its executed commands, and the matrices ``J_k^-1`` are
averaged across the scenario's recordings, step by step, as the Monte Carlo
RMSE averages squared errors across the same recordings. Each recording's
recursion is the bound given what every estimator is given (its odometry, its
prior's mean), with ``F`` and ``H`` evaluated at the truth rather than
averaged over the belief around it: exact for a model that is linear across
that belief, which is what smooth ranges and the probes below make sure of.
A bound given the observed odometry holds for each recording, so their
average bounds the average. The controller's dependence on the readings
(from which an estimator that knew it could infer the executed command) is
not used: the bound is for the problem the filters are set, odometry and
ranges.

When it is a bound. Each scenario's bound carries the reasons it is not one
(:attr:`Bound.reasons`, :mod:`filter_zoo.comparisons.measures.regularity`):
a uniform prior or a kidnap, a noise model that declares itself irregular,
the free-space constraint within reach of the truth (3 standard deviations
of the bound) at more than 1 step in 1000, or a beam whose range jumps
(a cylinder's silhouette, an outer corner) within reach at more than 1
beam-step in 1000. Where there is a reason, the report shows the ratio as a
reference, not a bound, with the reason. (Measured before these checks
existed: a 2000-particle filter's RMSE came out below the bound on
``near-cylinder``, where many beams hit the cylinder and some change surface
each step, and on ``wide-belief``, where the belief reaches the walls and
the cylinder.)

:func:`information_recursion` is the bare recursion, fed ``F``, ``Q`` and the
measurement information directly; on a linear-Gaussian model it reproduces
the Kalman filter's covariance (the test checks this against filterpy).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from filter_zoo.comparisons.measures.regularity import Regularity, combine, trajectory_regularity
from filter_zoo.estimators.priors import GaussianPrior, Prior, UniformPrior
from filter_zoo.world.kinematics import unicycle_jacobians
from filter_zoo.world.maps.protocol import DifferentiableMap, Map
from filter_zoo.world.recording import Recording
from filter_zoo.world.sensors.rangefinder import Rangefinder


def information_recursion(
    initial_information: np.ndarray,
    transitions: np.ndarray,
    process_covariances: np.ndarray,
    measurement_information: np.ndarray,
    restarts: np.ndarray | None = None,
) -> np.ndarray:
    """Run ``J_{k+1} = (Q_k + F_k J_k^-1 F_k^T)^-1 + I_{k+1}``, batched.

    Parameters
    ----------
    initial_information : numpy.ndarray, shape (..., n, n)
        ``J_0`` (already including the first measurement's information).
    transitions : numpy.ndarray, shape (..., K, n, n)
        ``F_k``.
    process_covariances : numpy.ndarray, shape (..., K, n, n)
        ``Q_k``.
    measurement_information : numpy.ndarray, shape (..., K, n, n)
        ``I_{k+1} = E[H^T R^-1 H]`` added after step ``k``.
    restarts : numpy.ndarray, shape (..., K, n, n), optional
        Where finite, replaces the predicted information of step ``k`` (a
        kidnap: prior information again); NaN elsewhere.

    Returns
    -------
    numpy.ndarray, shape (..., K + 1, n, n)
        ``J_0 .. J_K``.
    """
    information = np.asarray(initial_information, dtype=float)
    transitions = np.asarray(transitions, dtype=float)
    process_covariances = np.asarray(process_covariances, dtype=float)
    measurement_information = np.asarray(measurement_information, dtype=float)
    steps = transitions.shape[-3]
    out = np.empty(information.shape[:-2] + (steps + 1,) + information.shape[-2:])
    out[..., 0, :, :] = information
    for k in range(steps):
        F = transitions[..., k, :, :]
        # Predicted covariance Q + F J^-1 F^T, then back to information.
        predicted = process_covariances[..., k, :, :] + F @ np.linalg.solve(information, np.swapaxes(F, -1, -2))
        prior_information = np.linalg.inv(predicted)
        if restarts is not None:
            restart = restarts[..., k, :, :]
            use = np.isfinite(restart).all(axis=(-1, -2), keepdims=True)
            prior_information = np.where(use, np.nan_to_num(restart), prior_information)
        information = prior_information + measurement_information[..., k, :, :]
        information = 0.5 * (information + np.swapaxes(information, -1, -2))
        out[..., k + 1, :, :] = information
    return out


def range_fisher_information(noise: object) -> float:
    """Fisher information (1/m^2) of one reading about its expected range: the noise model's ``fisher_information()``.

    Raises
    ------
    ValueError
        For a noise object without ``fisher_information`` (one that does not
        subclass :class:`~filter_zoo.world.sensors.noise.RangeNoise`).
    """
    information = getattr(noise, "fisher_information", None)
    if not callable(information):
        raise ValueError(
            f"no Fisher information known for range noise {noise!r}; give it a fisher_information() "
            "(subclass filter_zoo.world.sensors.noise.RangeNoise)"
        )
    return float(information())


def measurement_information(arena: Map, rangefinder: Rangefinder, poses: np.ndarray) -> np.ndarray:
    """``sum_b i(r_b) h_b^T h_b`` at each pose: shape (N, 3, 3) for ``poses`` (N, 3).

    ``r_b`` is beam ``b``'s true range without the range limit, ``h_b`` its
    derivative and ``i`` the noise's censored information at the
    rangefinder's max range (module docstring): a beam whose range is far
    beyond max range adds nothing, one near it adds what "no return" says.

    Raises
    ------
    ValueError
        For a map without exact range derivatives (an occupancy grid, a scene
        file): the bound is left undefined there rather than approximated.
    """
    if not isinstance(arena, DifferentiableMap):
        raise ValueError(
            f"the Cramer-Rao bound needs exact range derivatives (the arena or a polygon map), "
            f"which a {type(arena).__name__} does not give"
        )
    ranges, jacobian, _ = arena.cast_jacobian(np.atleast_2d(poses), rangefinder.angles, math.inf)
    information = censored_information(rangefinder.noise, ranges, rangefinder.max_range)
    return np.einsum("nb,nbi,nbj->nij", information, jacobian, jacobian)


def censored_information(noise: object, ranges: np.ndarray, max_range: float) -> np.ndarray:
    """Per-reading information (1/m^2) at true ``ranges``: the noise model's ``censored_information``.

    Raises
    ------
    ValueError
        For a noise object without it (one that does not subclass
        :class:`~filter_zoo.world.sensors.noise.RangeNoise`).
    """
    information = getattr(noise, "censored_information", None)
    if not callable(information):
        raise ValueError(
            f"no censored Fisher information known for range noise {noise!r} "
            "(subclass filter_zoo.world.sensors.noise.RangeNoise)"
        )
    return np.asarray(information(ranges, max_range), dtype=float)


def prior_information(prior: Prior, arena: Map) -> np.ndarray:
    """Information (3, 3) of the prior: ``cov^-1`` (moment-matched for a uniform prior)."""
    if not isinstance(prior, (GaussianPrior, UniformPrior)):
        raise ValueError(f"prior must be a GaussianPrior or UniformPrior, got {prior!r}")
    _, cov = prior.moments(arena)
    return np.linalg.inv(cov)


def trajectory_information(recording: Recording, prior: Prior) -> np.ndarray:
    """The information matrices ``J_0 .. J_K`` (K+1, 3, 3) along one recording's true trajectory."""
    arena, rangefinder = recording.arena, recording.rangefinder
    poses, executed, dt = recording.poses, recording.executed, recording.dt
    steps = recording.steps
    transitions = np.empty((steps, 3, 3))
    process = np.empty((steps, 3, 3))
    for k in range(steps):
        u, w = executed[k]
        transitions[k], G = unicycle_jacobians(poses[k], float(u), float(w), dt)
        process[k] = G @ recording.odometry_noise.covariance(float(u), float(w)) @ G.T
    measured = measurement_information(arena, rangefinder, poses)
    start = prior_information(prior, arena)
    restarts = np.full((steps, 3, 3), np.nan)
    if recording.kidnap_step >= 0:
        restarts[recording.kidnap_step] = prior_information(UniformPrior(), arena)
    return information_recursion(start + measured[0], transitions, process, measured[1:], restarts)


#: The reason a bound stored without its regularity check (by an earlier version) gives.
UNCHECKED = "its regularity conditions were not checked (stored by an earlier version)"


@dataclass(frozen=True, eq=False)
class Bound:
    """The bound for one scenario, averaged over its recordings.

    Attributes
    ----------
    times : numpy.ndarray, shape (K+1,)
    covariance : numpy.ndarray, shape (K+1, 3, 3)
        Mean over recordings of ``J_k^-1``.
    runs : int
        Number of recordings averaged.
    reasons : tuple of str
        Why it is not a lower bound here (module docstring); empty when it is.
    """

    times: np.ndarray
    covariance: np.ndarray
    runs: int
    reasons: tuple[str, ...] = (UNCHECKED,)

    @property
    def is_bound(self) -> bool:
        """Whether the regularity conditions hold, so that no estimator can beat it beyond Monte Carlo error."""
        return not self.reasons

    @property
    def kind(self) -> str:
        """``"bound"``, or ``"reference"`` where the conditions fail: the word the report uses."""
        return "bound" if self.is_bound else "reference"

    @property
    def position(self) -> np.ndarray:
        """Bound on the position RMSE at each step, ``sqrt(trace of the xy block)`` (m), shape (K+1,)."""
        return np.sqrt(self.covariance[:, 0, 0] + self.covariance[:, 1, 1])

    @property
    def heading(self) -> np.ndarray:
        """Bound on the heading RMSE at each step (rad), shape (K+1,)."""
        return np.sqrt(self.covariance[:, 2, 2])

    @property
    def position_rms(self) -> float:
        """Whole-run bound on the position RMSE (m): the RMS of :attr:`position` over steps."""
        return float(np.sqrt(np.mean(self.covariance[:, 0, 0] + self.covariance[:, 1, 1])))


def scenario_bound(recordings: Sequence[Recording], priors: Sequence[Prior]) -> Bound:
    """Average the trajectory-conditional bound ``J_k^-1`` over recordings of one scenario.

    Parameters
    ----------
    recordings : sequence of Recording
        All with the same number of steps.
    priors : sequence of Prior
        The estimators' prior for each recording (the same one they were reset with).
    """
    if not recordings:
        raise ValueError("recordings must hold at least one recording, got none")
    if len(priors) != len(recordings):
        raise ValueError(f"priors must have one entry per recording ({len(recordings)}), got {len(priors)}")
    steps = {recording.steps for recording in recordings}
    if len(steps) != 1:
        raise ValueError(f"recordings must all have the same number of steps, got {sorted(steps)}")
    shares = [bound_share(recording, prior) for recording, prior in zip(recordings, priors)]
    return average_bound(
        recordings[0].times, [share.inverse for share in shares], combine([share.regularity for share in shares])
    )


def inverse_information(recording: Recording, prior: Prior) -> np.ndarray:
    """``J_k^-1`` (K+1, 3, 3) along one recording's true trajectory."""
    return np.linalg.inv(trajectory_information(recording, prior))


@dataclass(frozen=True, eq=False)
class BoundShare:
    """One recording's share of a scenario's bound: ``J_k^-1`` (K+1, 3, 3) and its :class:`Regularity`.

    A sweep computes it where the recording is simulated, in parallel, and
    :func:`average_bound` combines the shares.
    """

    inverse: np.ndarray
    regularity: Regularity


def bound_share(recording: Recording, prior: Prior) -> BoundShare:
    """:func:`inverse_information` and the regularity check of the trajectory against it."""
    inverse = inverse_information(recording, prior)
    return BoundShare(inverse, trajectory_regularity(recording, prior, inverse))


def average_bound(times: np.ndarray, inverses: Sequence[np.ndarray], regularity: Regularity | None = None) -> Bound:
    """The :class:`Bound` averaging the recordings' ``J_k^-1`` (each (K+1, 3, 3)), summed in the order given.

    ``regularity`` (the recordings' checks combined) gives its reasons;
    without it the bound says its conditions were not checked.
    """
    covariance = np.zeros(np.shape(inverses[0]))
    for inverse in inverses:
        covariance += inverse
    reasons = (UNCHECKED,) if regularity is None else regularity.reasons()
    return Bound(times=np.array(times), covariance=covariance / len(inverses), runs=len(inverses), reasons=reasons)


def beaten_reason(label: str, ratio: float, high: float) -> str:
    """The reason a bound that passed its checks is still called a reference: ``label`` beat it beyond Monte Carlo error.

    The regularity checks are a sufficient screen, not a proof; an estimator
    whose mean ratio's interval lies below 1 shows that something they do not
    see (a constraint or jump just beyond reach, say) carries information.
    """
    return f"{label} beats it beyond Monte Carlo error (mean ratio {ratio:.3g}, interval up to {high:.3g})"


def ratio_to_bound(rmse: float, bound: Bound) -> float:
    """An estimator's whole-run position RMSE as a multiple of the bound (>= 1 up to Monte Carlo error where it is one)."""
    return rmse / bound.position_rms if bound.position_rms > 0 else math.nan
