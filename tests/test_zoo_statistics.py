"""The zoo's newer estimators on the built-in scenarios, run exactly as ``filter-zoo run`` runs them.

Run ``r`` of root seed :data:`EVALUATION_SEED` is simulated from
:func:`~filter_zoo.comparisons.sweeps.workers.world_seed` and each estimator
gets its :func:`~filter_zoo.comparisons.sweeps.workers.trial_task` stream, so
these are the trials of::

    filter-zoo run global --estimators grid,gsf,ekf,iekf,inekf --runs 100 --seed 4242 --out DIR
    filter-zoo run tracking --estimators ekf,inekf,rpf,pf,pf:progressive_ess=0:regularise=False --runs 50 --seed 4242 --out DIR

whose figures the README quotes. No estimator was tuned on root seed 4242
(``rpf``'s bandwidth is Musso et al.'s, not tuned, and its progressive
correction and particle count were chosen on seeds 11 and 12, though the
diagnosis that led to the count, its over-confidence being Monte Carlo
error, was made on seed 4242's recordings with re-based ranges; ``gsf``'s pruning was
chosen on 11, 12 and 13; ``pf``'s regularisation comes from branch
``measure``, whose tests name seeds 11, 77 and 2024).

* Success rates: the one-sided exact binomial test of H0 "rate >= claim" at
  alpha = 0.05 (:func:`~filter_zoo.estimators.pytest_plugin.assert_success_rate`);
  the docstrings give the critical count and the power against a rate 10
  points below the claim.
* Consistency: Bar-Shalom's NEES test as the package runs it everywhere
  (:func:`~filter_zoo.estimators.pytest_plugin.assert_nees_consistent`): the
  run-averaged NEES inside the two-sided 95 % chi-square band at >= 90 % of
  the steps.
* Non-inferiority of the InEKF's RMSE: the paired signed-rank test of the
  per-run log ratio InEKF / EKF against ``log 1.05`` (one-sided, 0.05).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from filter_zoo.comparisons.judging.paired import compare_continuous
from filter_zoo.comparisons.scenarios import get_scenario
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.comparisons.sweeps.workers import trial_task, world_seed
from filter_zoo.estimators.power import binomial_power, critical_count
from filter_zoo.estimators.pytest_plugin import assert_nees_consistent, assert_success_rate
from filter_zoo.world.recording import Recording

EVALUATION_SEED = 4242
ALPHA = 0.05
GLOBAL_RUNS = 100
TRACKING_RUNS = 50


@functools.cache
def _recording(scenario: str, run: int) -> Recording:
    built_in = get_scenario(scenario)
    return built_in.simulate(world_seed(EVALUATION_SEED, built_in.recordings_key, run))


@functools.cache
def _trials(spec: str, scenario: str, runs: int) -> tuple:
    built_in = get_scenario(scenario)
    config = EstimatorConfig.parse(spec)
    results = []
    for run in range(runs):
        result = trial_task(built_in, config, _recording(scenario, run), run, EVALUATION_SEED)
        assert result.ok, result.error
        results.append(result)
    return tuple(results)


def _localised(spec: str) -> np.ndarray:
    return np.array([not result.metrics().lost for result in _trials(spec, "global", GLOBAL_RUNS)])


def _nees(spec: str) -> np.ndarray:
    return np.stack([result.nees for result in _trials(spec, "tracking", TRACKING_RUNS)])


@pytest.mark.slow
@pytest.mark.parametrize(
    ("spec", "claim", "critical", "shortfall", "power"), [("grid", 0.95, 90, 0.1, 0.94), ("gsf", 0.8, 72, 0.15, 0.94)]
)
def test_localises_globally_at_its_claimed_rate(
    spec: str, claim: float, critical: int, shortfall: float, power: float
) -> None:
    """``grid`` (``gsf``) ends localised in >= 95 % (80 %) of 100 ``global`` runs.

    Fails at ``critical`` successes or fewer: 90 of 100 for ``grid``, 72 of
    100 for ``gsf``. Power: 0.94 against a true rate of 85 % for ``grid``
    (``required_runs(0.95, 0.1)`` asks for 52 runs); for ``gsf`` the 100 runs
    the issue asks for give 0.70 against 70 % (``required_runs(0.8, 0.1)``
    asks for 116) and 0.94 against 65 %.
    """
    assert critical_count(GLOBAL_RUNS, claim, ALPHA) == critical
    assert binomial_power(GLOBAL_RUNS, claim, claim - shortfall, ALPHA) >= power
    flags = _localised(spec)
    print(f"{spec} global: {int(flags.sum())}/{flags.size} localised")
    assert_success_rate(flags, at_least=claim, alpha=ALPHA)


@pytest.mark.slow
def test_the_invariant_ekf_is_consistent_on_tracking() -> None:
    """The InEKF's run-averaged NEES over 50 ``tracking`` runs is inside the 95 % band at >= 90 % of the steps."""
    assert_nees_consistent(_nees("inekf"))


@pytest.mark.slow
def test_the_invariant_ekf_is_as_accurate_as_the_ekf_on_tracking_within_five_percent() -> None:
    """Paired, 50 ``tracking`` runs: the upper 95 % bound of the InEKF / EKF RMSE ratio is below 1.05."""
    ekf = np.array([result.metrics().position_rmse for result in _trials("ekf", "tracking", TRACKING_RUNS)])
    inekf = np.array([result.metrics().position_rmse for result in _trials("inekf", "tracking", TRACKING_RUNS)])
    result = compare_continuous(
        ekf, inekf, scale="log_ratio", alternative="less", null=math.log(1.05), confidence=1 - ALPHA
    )
    print(f"InEKF / EKF RMSE ratio {math.exp(result.effect):.4f}, upper bound {math.exp(result.high):.4f}")
    assert result.high < math.log(1.05) and result.p_value < ALPHA


PLAIN_SIR = "pf:progressive_ess=0:regularise=False"


@pytest.mark.slow
def test_the_regularised_filter_is_consistent_on_tracking() -> None:
    """The issue's goal for ``rpf``: its NEES over 50 ``tracking`` runs passes the band test.

    ``rpf``'s defaults (Musso et al.'s bandwidth, progressive correction at
    ``pf``'s target, 6000 particles) were fixed on seeds 11 and 12 (``rpf``'s
    docstring). Measured: 94.8 % of the steps in the band (mean NEES 3.08),
    where ``pf`` (2000 particles) has 89.7 % (mean 3.20), just short of 90 %.
    """
    assert_nees_consistent(_nees("rpf"))


@pytest.mark.slow
def test_the_regularised_filter_is_less_over_confident_than_pf_on_tracking() -> None:
    """Paired, 50 ``tracking`` runs: ``rpf``'s per-run mean NEES is below ``pf``'s (both are slightly above 3).

    One-sided signed-rank test of the log ratio against 0 at 0.05 (measured:
    ratio 0.971, upper bound 0.991, p = 0.007).
    """
    result = compare_continuous(
        _nees("pf").mean(axis=1), _nees("rpf").mean(axis=1), scale="log_ratio", alternative="less", null=0.0
    )
    assert result.high < 0.0 and result.p_value < ALPHA


@pytest.mark.slow
def test_the_plain_sir_filter_is_over_confident_on_tracking() -> None:
    """What ``pf`` is with its kernel and progressive correction switched off fails the band test, over-confident."""
    with pytest.raises(AssertionError, match="over-confident"):
        assert_nees_consistent(_nees(PLAIN_SIR))


@pytest.mark.slow
def test_the_regularisation_kernel_lowers_the_nees_of_the_plain_filter() -> None:
    """Paired, 50 ``tracking`` runs: ``rpf``'s per-run mean NEES is below the plain SIR filter's.

    One-sided signed-rank test of the log ratio against 0 at 0.05 (measured:
    ratio 0.889, upper bound 0.917, p = 1e-9).
    """
    plain = _nees(PLAIN_SIR).mean(axis=1)
    regularised = _nees("rpf").mean(axis=1)
    result = compare_continuous(plain, regularised, scale="log_ratio", alternative="less", null=0.0)
    assert result.high < 0.0 and result.p_value < ALPHA
