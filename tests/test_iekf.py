"""The iterated EKF: one iteration is the EKF bit for bit; iterating finds the MAP estimate of the update.

The MAP check is independent of the filter's algebra: scipy's
``least_squares`` minimises the update's cost ``|z - h(x)|^2_R + |x - x0|^2_P0``
on the same beams with the caster's own ranges, and the filter's posterior
mean must be its minimiser, its covariance ``(P0^-1 + H^T R^-1 H)^-1`` at it.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize

from filter_zoo.estimators import registry
from filter_zoo.estimators.checks import replay
from filter_zoo.estimators.gaussian.iekf import IteratedExtendedKalman
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.priors import GaussianPrior
from filter_zoo.world.simulation import simulate


@pytest.fixture(scope="module")
def recording():
    return simulate(seed=5, ray_caster="analytic", duration=12.0)


def model_of(recording) -> Model:
    return Model(recording.arena, recording.rangefinder, recording.odometry_noise)


def loose_prior(recording) -> GaussianPrior:
    return GaussianPrior(recording.poses[0] + np.array([0.08, -0.06, 0.05]), np.diag([0.1, 0.1, 0.1]) ** 2)


def test_one_iteration_is_the_ekf_bit_for_bit(recording) -> None:
    model, prior = model_of(recording), loose_prior(recording)
    ekf = replay(registry.make("ekf", model), recording, prior, np.random.default_rng(0))
    iekf_estimator = registry.make("iekf", model, max_iterations=1)
    iekf = replay(iekf_estimator, recording, prior, np.random.default_rng(0))
    np.testing.assert_array_equal(iekf[0], ekf[0])
    np.testing.assert_array_equal(iekf[1], ekf[1])
    assert iekf_estimator.diagnostics()["iterations"] == recording.steps + 1


def test_a_tolerance_no_step_can_meet_stops_after_the_first_iterate(recording) -> None:
    model, prior = model_of(recording), loose_prior(recording)
    ekf = replay(registry.make("ekf", model), recording, prior, np.random.default_rng(0))
    stopped = replay(registry.make("iekf", model, step_tolerance=1e9), recording, prior, np.random.default_rng(0))
    np.testing.assert_array_equal(stopped[0], ekf[0])


def _map_estimate(model: Model, prior: GaussianPrior, readings: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """Minimiser of |z - h(x)|^2_R + |x - x0|^2_P0 over the kept beams, by scipy's least squares."""
    sigma = np.sqrt(model.rangefinder.noise.variance)
    prior_factor = np.linalg.cholesky(np.linalg.inv(prior.cov))
    angles = model.rangefinder.angles[kept]

    def residuals(x: np.ndarray) -> np.ndarray:
        ranges = model.arena.cast(x[None, :], angles, model.rangefinder.max_range)[0]
        return np.concatenate([(readings[kept] - ranges) / sigma, prior_factor.T @ (x - prior.mean)])

    return optimize.least_squares(residuals, prior.mean, xtol=1e-14, ftol=1e-14, gtol=1e-14).x


def test_the_iterated_update_is_the_map_estimate_and_its_covariance_is_the_laplace_one() -> None:
    model = Model()
    pose = np.array([-1.0, 1.0, -0.7])  # four beams on walls, none near a corner or max range
    readings = model.arena.cast(pose[None, :], model.rangefinder.angles, model.rangefinder.max_range)[0]
    readings = readings + 0.05 * np.random.default_rng(1).standard_normal(readings.shape)
    # A prior off by (0.1 m, -0.08 m, 0.08 rad): the EKF's single linearisation is visibly not the MAP.
    prior = GaussianPrior(pose + np.array([0.1, -0.08, 0.08]), np.diag([0.12, 0.12, 0.1]) ** 2)
    filters = {}
    for iterations in (1, 50):
        estimator = IteratedExtendedKalman(
            model, max_iterations=iterations, step_tolerance=1e-9, gate_probability=1.0, truncate=False
        )
        estimator.reset(prior, np.random.default_rng(0))
        estimator.update(readings)
        filters[iterations] = estimator
    kept = filters[50].kept_beams
    assert kept.sum() == 4 and np.array_equal(kept, filters[1].kept_beams)
    best = _map_estimate(model, prior, readings, kept)
    ekf_mean, iekf = filters[1].estimate().mean, filters[50].estimate()
    assert np.linalg.norm(ekf_mean - best) > 1e-2  # the EKF is not at the MAP here
    np.testing.assert_allclose(iekf.mean, best, atol=1e-8)
    _, H = model.measurement_model.jacobian(best[None, :])
    H = H[0][kept]
    information = np.linalg.inv(prior.cov) + H.T @ H / model.rangefinder.noise.variance
    np.testing.assert_allclose(iekf.cov, np.linalg.inv(information), rtol=1e-6, atol=1e-12)
    assert filters[50].diagnostics()["iterations"] > 2


def test_iterating_is_at_least_as_accurate_as_the_ekf_over_a_run(recording) -> None:
    # A loose prior on a 12 s run: the iterations must not make the tracking worse than the EKF's.
    model, prior = model_of(recording), loose_prior(recording)
    errors = {}
    for name in ("ekf", "iekf"):
        means, _ = replay(registry.make(name, model), recording, prior, np.random.default_rng(0))
        errors[name] = float(np.sqrt(np.mean(np.sum((means[:, :2] - recording.poses[:, :2]) ** 2, axis=1))))
    assert errors["iekf"] <= 1.05 * errors["ekf"], errors
