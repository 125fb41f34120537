"""The regularised particle filter: its bandwidth against Musso et al.'s formula, its kernels, its jitter.

Every Monte Carlo check uses a fixed seed and a tolerance of five standard
errors of the statistic it checks (so a correct kernel fails one in about
three million runs; a wrong variance by 10 % fails at these sample sizes).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special, stats

from filter_zoo.estimators import registry
from filter_zoo.estimators.checks import replay
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.particle.regularisation import (
    kernel_draws,
    optimal_bandwidth,
    regularise,
    unit_ball_volume,
)
from filter_zoo.estimators.particle.rpf import RegularisedParticleFilter
from filter_zoo.estimators.priors import GaussianPrior
from filter_zoo.world.simulation import simulate

DRAWS = 200_000


def musso_epanechnikov(count: int, n: int) -> float:
    """h_opt = A N^(-1/(n+4)), A = [8 c_n^-1 (n + 4) (2 sqrt(pi))^n]^(1/(n+4)) (Musso, Oudjane, Le Gland 2001)."""
    volume = math.pi ** (n / 2) / special.gamma(n / 2 + 1)
    return (8 / volume * (n + 4) * (2 * math.sqrt(math.pi)) ** n) ** (1 / (n + 4)) * count ** (-1 / (n + 4))


@pytest.mark.parametrize("count", [1, 50, 2000, 10_000, 1_000_000])
@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_the_bandwidth_is_musso_et_als_optimal_one(count: int, n: int) -> None:
    assert optimal_bandwidth(count, n, "epanechnikov") == pytest.approx(musso_epanechnikov(count, n), rel=1e-12)
    assert optimal_bandwidth(count, n, "gaussian") == pytest.approx((4 / (count * (n + 2))) ** (1 / (n + 4)))


def test_the_bandwidth_for_the_pose_at_2000_particles() -> None:
    # By hand: c_3 = 4 pi / 3, A = (8 * 7 * (2 sqrt(pi))^3 / c_3)^(1/7) = 2.4912, h = A 2000^(-1/7) = 0.8411.
    assert unit_ball_volume(3) == pytest.approx(4 * math.pi / 3)
    assert optimal_bandwidth(2000) == pytest.approx(0.84109, abs=1e-5)
    estimator = RegularisedParticleFilter(Model())
    assert estimator.bandwidth(2000) == pytest.approx(0.6 * 0.84109, abs=1e-5)
    assert RegularisedParticleFilter(Model(), bandwidth_scale=1.0).bandwidth(500) == optimal_bandwidth(500)


def test_epanechnikov_draws_have_the_kernels_density() -> None:
    n = 3
    draws = kernel_draws(DRAWS, n, "epanechnikov", np.random.default_rng(1))
    radii = np.linalg.norm(draws, axis=1)
    assert radii.max() <= 1.0
    # |x|^2 of K(x) = (n + 2) / (2 c_n) (1 - |x|^2) on the unit ball is Beta(n/2, 2).
    assert stats.kstest(radii**2, stats.beta(n / 2, 2).cdf).pvalue > 1e-3
    variance = 1.0 / (n + 4)  # per coordinate: E[r^2] E[u_i^2] = (n / (n + 4)) (1 / n)
    # x_i = r u_i: E[x_i^4] = E[r^4] E[u_i^4] with E[u_i^4] = 3 / (n (n + 2)) and r^2 ~ Beta(n/2, 2).
    fourth = stats.beta(n / 2, 2).moment(2) * 3 / (n * (n + 2))
    standard_error = math.sqrt((fourth - variance**2) / DRAWS)
    np.testing.assert_allclose(np.mean(draws**2, axis=0), variance, atol=5 * standard_error)
    np.testing.assert_allclose(np.mean(draws, axis=0), 0.0, atol=5 * math.sqrt(variance / DRAWS))
    # Isotropic: the directions are uniform, so coordinates are uncorrelated.
    assert abs(np.corrcoef(draws[:, 0], draws[:, 1])[0, 1]) < 5 / math.sqrt(DRAWS)


def test_the_jitter_has_covariance_h_squared_times_the_kernels_times_the_sets() -> None:
    cov = np.array([[0.04, 0.01, 0.0], [0.01, 0.02, 0.003], [0.0, 0.003, 0.01]])
    poses = np.zeros((DRAWS, 3))
    h = 0.5
    moved = regularise(poses, cov, h, np.random.default_rng(2), "epanechnikov")
    empirical = np.cov(moved.T)
    expected = h**2 * cov / 7
    # Standard error of a sample covariance entry: sqrt((s_ii s_jj + s_ij^2) / N) for roughly Gaussian data.
    errors = np.sqrt((np.outer(np.diag(expected), np.diag(expected)) + expected**2) / DRAWS)
    assert (np.abs(empirical - expected) < 5 * errors + 1e-12).all()
    gaussian = regularise(poses, cov, h, np.random.default_rng(3), "gaussian")
    assert (
        np.abs(np.cov(gaussian.T) - h**2 * cov)
        < 5 * np.sqrt(2) * h**2 * np.sqrt(np.outer(*[np.diag(cov)] * 2)) / math.sqrt(DRAWS) + 1e-12
    ).all()


def test_headings_stay_wrapped_after_the_jitter() -> None:
    poses = np.tile([0.0, 0.0, math.pi - 1e-3], (1000, 1))
    moved = regularise(poses, np.diag([1e-4, 1e-4, 0.01]), 1.0, np.random.default_rng(4))
    assert ((moved[:, 2] > -math.pi) & (moved[:, 2] <= math.pi)).all()
    assert (moved[:, 2] < 0).any()  # some crossed the seam


def test_a_singular_set_covariance_still_jitters_along_its_support() -> None:
    cov = np.diag([0.01, 0.0, 0.0])
    moved = regularise(np.zeros((5000, 3)), cov, 1.0, np.random.default_rng(5))
    assert np.isfinite(moved).all() and moved[:, 0].std() > 0 and np.all(moved[:, 1:] == 0)


@pytest.mark.parametrize(
    ("call", "field"), [(lambda: optimal_bandwidth(0), "count"), (lambda: optimal_bandwidth(10, 3, "box"), "kernel")]
)
def test_bad_arguments_name_the_field(call, field) -> None:
    with pytest.raises(ValueError, match=field):
        call()


@pytest.fixture(scope="module")
def recording():
    return simulate(seed=5, ray_caster="analytic", duration=12.0)


def test_no_bandwidth_is_pf_bit_for_bit(recording) -> None:
    model = Model(recording.arena, recording.rangefinder, recording.odometry_noise)
    prior = GaussianPrior(recording.poses[0], np.diag([0.05, 0.05, 0.05]) ** 2)
    pf = replay(registry.make("pf", model), recording, prior, np.random.default_rng(0))
    rpf = replay(registry.make("rpf", model, bandwidth_scale=0.0), recording, prior, np.random.default_rng(0))
    np.testing.assert_array_equal(rpf[0], pf[0])
    np.testing.assert_array_equal(rpf[1], pf[1])


def test_each_resampling_is_followed_by_a_jitter_that_keeps_every_particle_distinct(recording) -> None:
    model = Model(recording.arena, recording.rangefinder, recording.odometry_noise)
    prior = GaussianPrior(recording.poses[0], np.diag([0.05, 0.05, 0.05]) ** 2)
    estimator = registry.make("rpf", model)
    replay(estimator, recording, prior, np.random.default_rng(0), steps=40)
    info = estimator.diagnostics()
    assert info["resamples"] > 0 and info["regularisations"] == info["resamples"]
    assert len(np.unique(estimator.poses, axis=0)) == estimator.particle_total
