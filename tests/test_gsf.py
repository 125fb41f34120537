"""The Gaussian-sum filter: one component is the EKF bit for bit; the weights, pruning and merging follow their rules.

The weight check recomputes each component's innovation likelihood from the
caster's own ranges and Jacobian and scipy's multivariate normal, not from
filterpy's stored innovation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from filter_zoo.estimators import registry
from filter_zoo.estimators.checks import replay
from filter_zoo.estimators.gaussian.gsf import GaussianSumFilter, mixture_moments
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.priors import GaussianPrior, UniformPrior, free_space_lattice
from filter_zoo.world.simulation import simulate


@pytest.fixture(scope="module")
def recording():
    return simulate(seed=5, ray_caster="analytic", duration=12.0)


def model_of(recording) -> Model:
    return Model(recording.arena, recording.rangefinder, recording.odometry_noise)


def test_one_component_is_the_ekf_bit_for_bit(recording) -> None:
    model = model_of(recording)
    prior = GaussianPrior(recording.poses[0] + np.array([0.08, -0.06, 0.05]), np.diag([0.1, 0.1, 0.1]) ** 2)
    ekf = replay(registry.make("ekf", model), recording, prior, np.random.default_rng(0))
    estimator = registry.make("gsf", model)
    gsf = replay(estimator, recording, prior, np.random.default_rng(0))
    np.testing.assert_array_equal(gsf[0], ekf[0])
    np.testing.assert_array_equal(gsf[1], ekf[1])
    assert estimator.diagnostics()["components"] == 1


def test_a_uniform_prior_starts_one_component_per_free_lattice_cell() -> None:
    model = Model()
    estimator = GaussianSumFilter(model, spacing=0.8, headings=4)
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    starts = free_space_lattice(model.arena, 0.8, 4)
    particles = estimator.particles
    np.testing.assert_allclose(particles.poses, starts)
    np.testing.assert_allclose(particles.weights, np.full(len(starts), 1 / len(starts)))
    cell = np.diag([0.8**2 / 12, 0.8**2 / 12, (2 * math.pi / 4) ** 2 / 12])
    for component in estimator.components:
        np.testing.assert_allclose(component.estimate().cov, cell)
    # Five cells of 0.8 m across the 4 m arena, four heading cells: all 100 centres are free.
    np.testing.assert_allclose(np.unique(starts[:, 0]), [-1.6, -0.8, 0.0, 0.8, 1.6], atol=1e-12)
    np.testing.assert_allclose(
        np.unique(starts[:, 2]), [-0.75 * math.pi, -0.25 * math.pi, 0.25 * math.pi, 0.75 * math.pi]
    )
    assert len(starts) == 100


def _expected_scores(estimator: GaussianSumFilter, model: Model, starts: np.ndarray, cov: np.ndarray, readings):
    """Each component's log innovation likelihood over its kept beams plus the outlier density for the others."""
    scores = []
    variance = model.rangefinder.noise.variance
    for start, component in zip(starts, estimator.components):
        kept = component.kept_beams
        ranges, H = model.measurement_model.jacobian(start[None, :])
        innovation = readings[kept] - ranges[0][kept]
        H = H[0][kept]
        S = H @ cov @ H.T + variance * np.eye(int(kept.sum()))
        score = (len(readings) - kept.sum()) * -math.log(model.rangefinder.max_range)
        if kept.any():
            score += stats.multivariate_normal(np.zeros(int(kept.sum())), S).logpdf(innovation)
        scores.append(score)
    return np.array(scores)


def test_weights_are_multiplied_by_each_components_innovation_likelihood(recording) -> None:
    model = model_of(recording)
    estimator = GaussianSumFilter(model, prune_weight=0.0, merge_distance=0.0)
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    starts = estimator.particles.poses
    cov = estimator.components[0].estimate().cov
    readings = recording.ranges[0]
    estimator.update(readings)
    scores = _expected_scores(estimator, model, starts, cov, readings)
    assert np.isfinite(scores).all() and scores.std() > 1.0  # the scan tells the components apart
    expected = np.exp(scores - scores.max())
    np.testing.assert_allclose(estimator.weights, expected / expected.sum(), rtol=1e-9, atol=1e-300)


def test_pruning_drops_components_lighter_than_the_fraction_of_the_heaviest() -> None:
    estimator = GaussianSumFilter(Model(), spacing=0.8, headings=4, prune_weight=0.01)
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    count = len(estimator.components)
    log_weights = np.full(count, math.log(1e-3))
    log_weights[:3] = [0.0, math.log(0.02), math.log(0.009)]
    estimator.log_weights = log_weights - np.log(np.exp(log_weights).sum())
    kept = estimator.components[:2]
    estimator._prune()
    assert estimator.components == kept
    np.testing.assert_allclose(estimator.weights, [1 / 1.02, 0.02 / 1.02])
    assert estimator.diagnostics()["pruned"] == count - 2


def test_merging_joins_close_components_into_their_moment_matched_sum() -> None:
    estimator = GaussianSumFilter(Model(), spacing=0.8, headings=4, merge_distance=1.0)
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    estimator.components = estimator.components[:3]
    cov = np.diag([0.04, 0.04, 0.01])
    means = np.array([[0.0, -1.0, 0.1], [0.1, -1.05, 0.15], [1.0, 1.0, -2.0]])  # the first two are 0.6 sigma apart
    for component, mean in zip(estimator.components, means):
        component._set_state(mean, cov)
    weights = np.array([0.5, 0.3, 0.2])
    estimator.log_weights = np.log(weights)
    first, third = estimator.components[0], estimator.components[2]
    estimator._merge()
    assert estimator.components == [first, third]
    np.testing.assert_allclose(estimator.weights, [0.8, 0.2])
    share = weights[:2] / 0.8
    mean = share @ means[:2]
    mean[2] = math.atan2(share @ np.sin(means[:2, 2]), share @ np.cos(means[:2, 2]))  # the circular mean
    spread = sum(s * (cov + np.outer(m - mean, m - mean)) for s, m in zip(share, means[:2]))
    merged = first.estimate()
    np.testing.assert_allclose(merged.mean, mean, atol=1e-12)
    np.testing.assert_allclose(merged.cov, spread, atol=1e-12)
    assert estimator.diagnostics()["merged"] == 1


def test_mixture_moments_take_the_heading_across_the_seam() -> None:
    means = np.array([[0.0, 0.0, math.pi - 0.1], [0.0, 0.0, -math.pi + 0.1]])
    covs = np.repeat(np.eye(3)[None] * 0.01, 2, axis=0)
    mean, cov = mixture_moments(means, covs, np.array([0.5, 0.5]))
    assert abs(abs(mean[2]) - math.pi) < 1e-12
    assert cov[2, 2] == pytest.approx(0.01 + 0.1**2)


def test_localises_from_a_uniform_prior_on_a_run(recording) -> None:
    model = model_of(recording)
    means, _ = replay(registry.make("gsf", model), recording, UniformPrior(), np.random.default_rng(0))
    final = np.hypot(*(means[-10:, :2] - recording.poses[-10:, :2]).T)
    assert final.max() < 0.1, final
