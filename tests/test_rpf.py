"""The regularised particle filter: its bandwidth against Musso et al.'s formula, the shared kernel it applies.

The kernel itself (its mean and covariance, the compiled moments) is tested in
tests/test_particle_regularisation.py; here, that ``rpf`` applies it after every
resampling of a narrow belief at ``bandwidth_scale * h_opt(N)``.
"""

from __future__ import annotations

import numpy as np
import pytest

from filter_zoo.estimators import registry
from filter_zoo.estimators.checks import replay
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.particle.regularisation import regularise, weighted_moments
from filter_zoo.estimators.particle.rpf import RegularisedParticleFilter
from filter_zoo.estimators.priors import GaussianPrior
from filter_zoo.world.simulation import simulate


def musso_gaussian(count: int, n: int = 3) -> float:
    """h_opt = (4 / (N (n + 2)))^(1 / (n + 4)) (Musso, Oudjane and Le Gland 2001, eq. 12.6)."""
    return (4 / (count * (n + 2))) ** (1 / (n + 4))


@pytest.mark.parametrize("count", [1, 50, 2000, 10_000])
def test_the_bandwidth_is_musso_et_als_optimal_one(count: int) -> None:
    assert RegularisedParticleFilter(Model()).bandwidth(count) == pytest.approx(musso_gaussian(count), rel=1e-12)
    half = RegularisedParticleFilter(Model(), bandwidth_scale=0.5)
    assert half.bandwidth(count) == pytest.approx(0.5 * musso_gaussian(count), rel=1e-12)


def test_the_bandwidth_for_the_pose_at_2000_particles() -> None:
    # By hand: (4 / (2000 * 5))^(1/7) = (4e-4)^(1/7) = exp(ln(4e-4) / 7) = exp(-7.8240 / 7) = 0.32702.
    assert RegularisedParticleFilter(Model()).bandwidth(2000) == pytest.approx(0.32702, abs=1e-5)


@pytest.mark.parametrize("value", [-0.1, 1.5])
def test_a_bandwidth_scale_outside_0_1_names_the_field(value: float) -> None:
    with pytest.raises(ValueError, match="bandwidth_scale"):
        registry.validate("rpf", {"bandwidth_scale": value})


def test_the_kernel_move_is_the_shared_regularise_at_the_filters_bandwidth() -> None:
    rng = np.random.default_rng(3)
    estimator = RegularisedParticleFilter(Model())
    estimator.reset(GaussianPrior(np.array([1.0, 1.0, 0.2]), np.diag([0.01, 0.01, 0.01])), np.random.default_rng(0))
    weighted = rng.normal([1.0, 1.0, 0.2], 0.1, size=(estimator.particle_total, 3))
    weights = rng.random(len(weighted))
    weights /= weights.sum()
    resampled = estimator.poses[rng.integers(0, estimator.particle_total, estimator.particle_total)]
    estimator.poses = resampled.copy()
    state = estimator.rng.bit_generator.state
    estimator._regularise_from(weighted, weights)
    mean, cov = weighted_moments(weighted, weights)
    replayed = np.random.default_rng()
    replayed.bit_generator.state = state
    expected = regularise(resampled, mean, cov, replayed, musso_gaussian(len(weights)))
    np.testing.assert_array_equal(estimator.poses, expected)
    # The copies of a resampled set become distinct poses.
    assert len(np.unique(resampled, axis=0)) < len(np.unique(estimator.poses, axis=0)) == len(resampled)


@pytest.fixture(scope="module")
def recording():
    return simulate(seed=5, ray_caster="analytic", duration=12.0)


def _model_and_prior(recording):
    model = Model(recording.arena, recording.rangefinder, recording.odometry_noise)
    return model, GaussianPrior(recording.poses[0], np.diag([0.05, 0.05, 0.05]) ** 2)


def test_its_default_particle_count_is_three_times_pfs() -> None:
    # The count its docstring derives (the over-confidence left with the kernel is Monte Carlo error).
    assert registry.make("rpf", Model()).particle_count == 6000 == 3 * registry.make("pf", Model()).particle_count


def test_without_the_kernel_it_is_the_plain_sir_filter_bit_for_bit(recording) -> None:
    model, prior = _model_and_prior(recording)
    plain = {"regularise": False, "progressive_ess": 0.0, "particle_count": 6000}
    pf = replay(registry.make("pf", model, **plain), recording, prior, np.random.default_rng(0))
    rpf = replay(registry.make("rpf", model, **plain), recording, prior, np.random.default_rng(0))
    np.testing.assert_array_equal(rpf[0], pf[0])
    np.testing.assert_array_equal(rpf[1], pf[1])


def test_each_resampling_is_followed_by_the_kernel(recording) -> None:
    model, prior = _model_and_prior(recording)
    estimator = registry.make("rpf", model)
    replay(estimator, recording, prior, np.random.default_rng(0), steps=40)
    info = estimator.diagnostics()
    # Narrow throughout (a 5 cm prior on tracking): every resampling is regularised before the next motion,
    # except a resampling at the last update, which no motion has followed yet.
    assert info["resamples"] > 0 and info["resamples"] - 1 <= info["regularisations"] <= info["resamples"]
    # No scan of this run would collapse the set, so progressive correction never splits one.
    assert info.get("progressive_updates", 0) == 0
