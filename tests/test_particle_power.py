"""The run-count calculator that sizes the particle filters' statistical tests, against direct binomial sums."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from filter_zoo.estimators.power import binomial_power, critical_count, required_runs


def _direct_critical_count(runs: int, claimed: float, alpha: float) -> int:
    """Largest c with sum_{k<=c} C(n,k) p^k (1-p)^(n-k) < alpha, by summing the terms."""
    total, count = 0.0, -1
    for k in range(runs + 1):
        total += math.comb(runs, k) * claimed**k * (1 - claimed) ** (runs - k)
        if total >= alpha:
            break
        count = k
    return count


def _direct_power(runs: int, claimed: float, true_rate: float, alpha: float) -> float:
    count = _direct_critical_count(runs, claimed, alpha)
    return sum(math.comb(runs, k) * true_rate**k * (1 - true_rate) ** (runs - k) for k in range(count + 1))


@pytest.mark.parametrize(
    ("runs", "claimed", "alpha"), [(10, 0.9, 0.05), (25, 0.9, 0.05), (52, 0.95, 0.05), (6, 0.8, 0.01)]
)
def test_critical_count_is_the_largest_count_the_binomial_test_rejects(runs, claimed, alpha):
    count = critical_count(runs, claimed, alpha)
    assert count == _direct_critical_count(runs, claimed, alpha)
    # It agrees with the test the plug-in's assert_success_rate runs.
    if count >= 0:
        assert stats.binomtest(count, runs, claimed, alternative="less").pvalue < alpha
    assert stats.binomtest(count + 1, runs, claimed, alternative="less").pvalue >= alpha


@pytest.mark.parametrize(
    ("runs", "claimed", "true_rate"), [(10, 0.9, 0.7), (20, 0.9, 0.7), (78, 0.9, 0.8), (40, 0.5, 0.3)]
)
def test_binomial_power_equals_the_direct_sum(runs, claimed, true_rate):
    assert binomial_power(runs, claimed, true_rate) == pytest.approx(_direct_power(runs, claimed, true_rate, 0.05))


def test_required_runs_is_the_smallest_run_count_reaching_the_power():
    requirement = required_runs(0.9, 0.1)
    assert (requirement.runs, requirement.critical_count) == (78, 65)
    assert requirement.power == pytest.approx(_direct_power(78, 0.9, 0.8, 0.05))
    assert requirement.power >= 0.8 and requirement.size < 0.05
    assert all(_direct_power(n, 0.9, 0.8, 0.05) < 0.8 for n in range(1, 78))


@pytest.mark.parametrize(("claimed", "shortfall", "alpha", "power"), [(0.95, 0.1, 0.05, 0.8), (0.9, 0.2, 0.05, 0.5)])
def test_required_runs_matches_a_direct_search(claimed, shortfall, alpha, power):
    requirement = required_runs(claimed, shortfall, alpha, power)
    direct = next(n for n in range(1, 1000) if _direct_power(n, claimed, claimed - shortfall, alpha) >= power)
    assert requirement.runs == direct
    assert requirement.size == pytest.approx(stats.binom.cdf(requirement.critical_count, direct, claimed))


def test_critical_count_vectorises_over_run_counts():
    runs = np.arange(1, 60)
    np.testing.assert_array_equal(critical_count(runs, 0.9), [critical_count(int(n), 0.9) for n in runs])


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: required_runs(1.2, 0.1), "claimed"),
        (lambda: required_runs(0.9, 0.0), "shortfall"),
        (lambda: required_runs(0.1, 0.2), "shortfall"),
        (lambda: required_runs(0.9, 0.1, alpha=0.0), "alpha"),
        (lambda: required_runs(0.9, 0.1, power=1.0), "power"),
        (lambda: binomial_power(0, 0.9, 0.8), "runs"),
        (lambda: binomial_power(10, 0.9, -0.1), "true_rate"),
    ],
)
def test_bad_arguments_name_the_field(call, field):
    with pytest.raises(ValueError, match=field):
        call()
