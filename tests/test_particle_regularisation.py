"""Regularisation and progressive correction (estimators/particle/regularisation.py and the shared base)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from filter_zoo.estimators import registry
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.particle.regularisation import (
    kernel_bandwidth,
    regularise,
    tempering_exponent,
    weighted_moments,
)
from filter_zoo.estimators.priors import GaussianPrior
from filter_zoo.estimators.statistics import weighted_pose_moments
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.sensors.noise import GaussianRangeNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder
from filter_zoo.world.simulation import simulate


def test_the_bandwidth_is_the_gaussian_optimum() -> None:
    assert kernel_bandwidth(2000) == pytest.approx((4 / (5 * 2000)) ** (1 / 7))
    assert kernel_bandwidth(1, 1) == pytest.approx((4 / 3) ** 0.2)  # above 1: regularise refuses it
    with pytest.raises(ValueError, match="count"):
        kernel_bandwidth(0)


def test_compiled_moments_equal_the_statistics_module() -> None:
    rng = np.random.default_rng(4)
    poses = rng.normal([0.5, -1.0, 3.0], [0.1, 0.3, 0.4], (5000, 3))  # headings straddle +-pi
    weights = rng.random(5000)
    weights /= weights.sum()
    mean, cov = weighted_moments(poses, weights)
    expected_mean, expected_cov = weighted_pose_moments(poses, weights)
    np.testing.assert_allclose(mean, expected_mean, atol=1e-12)
    np.testing.assert_allclose(cov, expected_cov, atol=1e-12)


def test_the_kernel_keeps_the_mean_and_covariance() -> None:
    """A resampled set of a known Gaussian, moved: its moments stay those of the Gaussian.

    20,000 draws copied 10 times each, moved with bandwidth 0.5: each coordinate's mean is within 4 standard
    errors (sd / sqrt(20,000)) of the Gaussian's and each variance within 4 standard errors (sqrt(2 / 20,000),
    1.4 %) of it, where a kernel without shrinkage would inflate it by h^2 = 25 %. Probability of a false
    failure below 1e-3 for the six checks together.
    """
    rng = np.random.default_rng(7)
    mean = np.array([1.0, -0.5, math.pi - 0.05])
    sd = np.array([0.02, 0.05, 0.1])
    cov = np.diag(sd**2)
    count = 200_000
    # Resampled: few distinct values, copied; the kernel must spread them out again.
    distinct = mean + sd * rng.standard_normal((count // 10, 3))
    poses = np.repeat(distinct, 10, axis=0)
    poses[:, 2] = (poses[:, 2] + math.pi) % (2 * math.pi) - math.pi
    moved = regularise(poses, mean, cov, rng, 0.5)
    moved_mean, moved_cov = weighted_pose_moments(moved, np.full(count, 1 / count))
    draws = count // 10
    assert np.all(np.abs(moved_mean - mean) < 4 * sd / math.sqrt(draws))
    assert np.all(np.abs(np.diag(moved_cov) / sd**2 - 1) < 4 * math.sqrt(2 / draws))
    assert len(np.unique(moved[:, 0])) == count  # every copy moved somewhere of its own
    assert np.all((moved[:, 2] > -math.pi) & (moved[:, 2] <= math.pi))


def test_a_move_off_the_map_is_refused_when_asked() -> None:
    arena = Arena()
    poses = np.tile([1.9, 0.0, 0.0], (1000, 1))  # 4.75 cm from the right wall's limit
    moved = regularise(poses, poses[0], np.diag([0.05**2, 1e-6, 1e-6]), np.random.default_rng(1), 0.5, arena.is_valid)
    assert arena.is_valid(moved).all()
    assert (moved[:, 0] != 1.9).any() and (moved[:, 0] == 1.9).any()  # some moved, some stayed
    with pytest.raises(ValueError, match="bandwidth"):
        regularise(poses, poses[0], np.eye(3), np.random.default_rng(1), 1.0)


def test_fewer_halvings_stay_below_and_near_the_exact_exponent() -> None:
    rng = np.random.default_rng(3)
    log_weights, log_likelihood = np.full(1000, -math.log(1000)), -0.5 * (rng.normal(size=1000) / 0.01) ** 2
    exact = tempering_exponent(log_weights, log_likelihood, 500.0)
    coarse = tempering_exponent(log_weights, log_likelihood, 500.0, halvings=12)
    assert exact - 2**-12 <= coarse <= exact


@pytest.fixture(scope="module")
def collapse() -> tuple[Model, GaussianPrior, np.ndarray]:
    """A 1 cm range noise against a 0.1 m, 0.1 rad prior: the first scan leaves a handful of 2000 particles."""
    model = Model(rangefinder=Rangefinder(noise=GaussianRangeNoise(0.01)))
    recording = simulate(duration=1.0, seed=12, ray_caster="analytic", rangefinder=model.rangefinder)
    return model, GaussianPrior(recording.poses[0], np.diag([0.1**2] * 3)), recording.ranges[0]


# amcl (main's ROS amcl, whose parameters are amcl's) is not regularised: pf only.
@pytest.mark.parametrize("name", ["pf"])
def test_a_collapsing_scan_is_applied_in_stages(name: str, collapse: tuple) -> None:
    model, prior, ranges = collapse
    plain = registry.make(name, model, progressive_ess=0.0, regularise=False)
    plain.reset(prior, np.random.default_rng(5))
    plain.update(ranges)
    staged = registry.make(name, model)
    staged.reset(prior, np.random.default_rng(5))
    staged.update(ranges)
    counters = staged.diagnostics()
    assert counters["progressive_updates"] == 1 and counters["correction_stages"] >= 3
    # amcl resamples after every scan; compare the distinct positions it keeps (the weighted set for pf).
    distinct = {estimator: len(np.unique(estimator.poses[:, 0])) for estimator in (plain, staged)}
    assert distinct[plain] < 50 < 500 < distinct[staged], distinct
    # The staged update carries the whole likelihood: its posterior is as narrow as the plain one's, not wider
    # (a tempered update without completion would leave it near the prior's 0.1 m).
    spread = {estimator: math.sqrt(np.trace(estimator.estimate().cov[:2, :2])) for estimator in (plain, staged)}
    assert spread[staged] < 0.05
