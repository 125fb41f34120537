"""Resampling schemes: the same algorithms as filterpy's, unbiased, reproducible, and the ESS trigger."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.monte_carlo import resampling as filterpy_resampling
from scipy import stats

from filter_zoo.estimators.particle.resampling import (
    RESAMPLERS,
    EffectiveSampleSizeTrigger,
    effective_sample_size,
    get_resampler,
    multinomial,
    residual,
    stratified,
    systematic,
)


def _random_weights(seed: int, n: int = 64) -> np.ndarray:
    weights = np.random.default_rng(seed).gamma(0.5, size=n)
    weights[::7] = 0.0  # zero-weight particles must never be selected
    return weights / weights.sum()


@pytest.mark.parametrize(
    ("ours", "theirs"),
    [
        (systematic, filterpy_resampling.systematic_resample),
        (stratified, filterpy_resampling.stratified_resample),
        (multinomial, filterpy_resampling.multinomial_resample),
    ],
)
@pytest.mark.parametrize("seed", range(5))
def test_same_indices_as_filterpy_on_the_same_uniforms(monkeypatch, ours, theirs, seed):
    weights = _random_weights(seed)
    # filterpy calls numpy.random.random(); give it the uniforms a twin of our generator draws.
    twin = np.random.default_rng(100 + seed)
    monkeypatch.setattr(filterpy_resampling, "random", lambda *size: twin.random(*size))
    expected = theirs(weights)
    got = ours(weights, np.random.default_rng(100 + seed))
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("seed", range(5))
def test_residual_deterministic_copies_match_filterpy(seed):
    # filterpy's residual_resample takes floor(N w) copies of each particle first, as ours does;
    # its remainder step uses weights - copies instead of N w - copies (filterpy issue #290), so
    # only the deterministic part is compared; unbiasedness is checked below.
    weights = _random_weights(seed)
    n = len(weights)
    copies = np.floor(n * weights).astype(int)
    indices = residual(weights, np.random.default_rng(seed))
    deterministic = copies.sum()
    np.testing.assert_array_equal(indices[:deterministic], np.repeat(np.arange(n), copies))
    counts = np.bincount(indices, minlength=n)
    assert (counts >= copies).all() and (counts <= copies + 1 + (n - deterministic)).all()


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_offspring_counts_are_unbiased_chi_square(name):
    # E[offspring of i] = N w_i for every scheme. Summed over R runs, multinomial counts are
    # Multinomial(R N, w); the other schemes have lower variance, so Pearson's statistic is
    # conservative for them and a bias would still blow it up.
    weights = _random_weights(7, n=20)
    scheme = RESAMPLERS[name]
    rng = np.random.default_rng(11)
    runs = 4000
    totals = np.zeros(len(weights))
    for _ in range(runs):
        totals += np.bincount(scheme(weights, rng), minlength=len(weights))
    positive = weights > 0
    assert totals[~positive].sum() == 0
    expected = runs * len(weights) * weights[positive]
    result = stats.chisquare(totals[positive], expected)
    assert result.pvalue > 1e-3, (name, result)


def test_systematic_gives_floor_or_ceil_copies():
    weights = _random_weights(3, n=50)
    for seed in range(20):
        counts = np.bincount(systematic(weights, np.random.default_rng(seed)), minlength=50)
        assert (counts >= np.floor(50 * weights) - 1e-9).all()
        assert (counts <= np.ceil(50 * weights) + 1e-9).all()


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_contract_count_sorted_range_and_reproducible(name):
    scheme = get_resampler(name)
    weights = _random_weights(5, n=30)
    first = scheme(weights, np.random.default_rng(9), 75)
    again = scheme(weights, np.random.default_rng(9), 75)
    assert first.shape == (75,)
    assert first.min() >= 0 and first.max() < 30
    np.testing.assert_array_equal(first, again)
    assert (weights[first] > 0).all()
    assert scheme(weights, np.random.default_rng(9)).shape == (30,)
    # Unnormalised weights resample exactly like the normalised ones.
    np.testing.assert_array_equal(scheme(7.5 * weights, np.random.default_rng(9), 75), first)


def test_one_particle_with_all_the_weight_takes_every_slot():
    weights = np.zeros(10)
    weights[3] = 1.0
    for scheme in RESAMPLERS.values():
        np.testing.assert_array_equal(scheme(weights, np.random.default_rng(0)), np.full(10, 3))


@pytest.mark.parametrize(
    "weights",
    [np.zeros(4), np.array([0.5, -0.1, 0.6]), np.array([np.nan, 1.0]), np.array([np.inf, 1.0]), np.zeros(0)],
)
def test_bad_weights_raise_naming_weights(weights):
    for scheme in RESAMPLERS.values():
        with pytest.raises(ValueError, match="weights"):
            scheme(weights, np.random.default_rng(0))


def test_bad_count_and_generator():
    with pytest.raises(ValueError, match="count"):
        systematic(np.ones(3), np.random.default_rng(0), 0)
    with pytest.raises(ValueError, match="rng"):
        systematic(np.ones(3), np.random.RandomState(0))


def test_get_resampler_unknown_name_lists_the_known_ones():
    with pytest.raises(ValueError, match="multinomial.*residual.*stratified.*systematic.*'fancy'"):
        get_resampler("fancy")
    assert get_resampler("residual") is residual
    assert get_resampler(systematic) is systematic


def test_effective_sample_size_values():
    assert effective_sample_size(np.ones(8)) == pytest.approx(8.0)
    assert effective_sample_size(np.array([0.0, 1.0, 0.0])) == pytest.approx(1.0)
    # Two particles carrying the weight equally among four: ESS 2.
    assert effective_sample_size(np.array([2.0, 2.0, 0.0, 0.0])) == pytest.approx(2.0)
    weights = _random_weights(1)
    assert effective_sample_size(weights) == pytest.approx(1.0 / np.sum(weights**2))


def test_trigger_resamples_only_below_threshold():
    trigger = EffectiveSampleSizeTrigger("systematic", threshold=0.5)
    # ESS = 2 of 4 = threshold exactly: not below, so left alone.
    assert trigger(np.array([0.5, 0.5, 0.0, 0.0]), np.random.default_rng(0)) is None
    # ESS = 1/(0.7^2 + 3 * 0.1^2) = 1.92 < 2: resampled, with systematic's indices.
    weights = np.array([0.7, 0.1, 0.1, 0.1])
    np.testing.assert_array_equal(
        trigger(weights, np.random.default_rng(4)), systematic(weights, np.random.default_rng(4))
    )
    assert EffectiveSampleSizeTrigger(threshold=1.0).should_resample(weights)
    assert not EffectiveSampleSizeTrigger(threshold=0.0).should_resample(weights)
    with pytest.raises(ValueError, match="resample_threshold"):
        EffectiveSampleSizeTrigger(threshold=1.5)
    with pytest.raises(ValueError, match="resampler"):
        EffectiveSampleSizeTrigger("fancy")


@pytest.mark.parametrize("seed", range(4))
def test_both_compiled_searches_give_numpy_searchsorted_right(seed):
    """The resuming search (sorted positions) and the bucketed one (any order) are searchsorted(side="right")."""
    from filter_zoo.estimators.particle.resampling import _normalised_cumulative, _select, _select_unsorted

    rng = np.random.default_rng(seed)
    count = int(rng.integers(1, 3000))
    weights = rng.random(count) ** 8  # heavy tails: most buckets empty or crowded
    weights[rng.random(count) < 0.3] = 0.0  # zero-weight runs, whose cumulative entries repeat
    weights[0] += 1e-3
    cumulative = _normalised_cumulative(weights)
    # Uniforms, every bucket edge b / N and its neighbours, the cumulative values themselves, 0 and 1^-.
    edges = np.arange(count) / count
    positions = np.concatenate(
        [rng.random(5000), edges, np.nextafter(edges, 0.0), np.nextafter(edges, 1.0), cumulative[:-1], [0.0]]
    )
    positions = positions[(positions >= 0.0) & (positions < 1.0)]
    expected = np.searchsorted(cumulative, positions, side="right")
    np.testing.assert_array_equal(_select_unsorted(cumulative, positions), expected)
    np.testing.assert_array_equal(_select(cumulative, np.sort(positions)), np.sort(expected))
    assert weights[expected].min() > 0.0
