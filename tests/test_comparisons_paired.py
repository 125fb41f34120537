"""Paired tests and verdicts on synthetic data with known answers.

Error-rate checks use 2,000 simulated comparisons: the standard error of a
rejection rate near alpha = 0.05 is sqrt(0.05 * 0.95 / 2000) = 0.0049, so
"within two standard errors" is a 0.0097 band (a correct test fails it with
probability ~5 %, here with fixed seeds it is decided once).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from filter_zoo.comparisons.judging import paired
from filter_zoo.comparisons.judging.paired_flags import EXACT_MAX_PAIRS as EXACT_MAX_FLAG_PAIRS
from filter_zoo.comparisons.judging.paired_flags import rate_difference, tango_statistic
from filter_zoo.comparisons.judging.rank_tests import (
    EXACT_MAX_PAIRS,
    shift_interval,
    signed_rank_distribution,
    walsh_averages,
    walsh_count_at_most,
    walsh_order_statistic,
)
from filter_zoo.comparisons.judging.verdicts import Claim, judge, verdict_table

ALPHA = 0.05
SIMULATIONS = 2000
TWO_SE = 2 * math.sqrt(ALPHA * (1 - ALPHA) / SIMULATIONS)


# ---------------------------------------------------------------- the signed-rank statistic
def test_the_null_distribution_is_the_exact_one() -> None:
    # n = 3: T+ takes 0..6 with counts 1, 1, 1, 2, 1, 1, 1 over the 8 sign patterns.
    np.testing.assert_allclose(signed_rank_distribution(3) * 8, [1, 1, 1, 2, 1, 1, 1])
    assert signed_rank_distribution(25).sum() == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(6))
def test_p_values_are_scipys_exact_wilcoxon_and_the_interval_inverts_the_test(seed: int) -> None:
    rng = np.random.default_rng(seed)
    effects = rng.normal(0.3, 1.0, size=int(rng.integers(6, 30)))
    for null, alternative in ((0.0, "two-sided"), (0.5, "less"), (-0.2, "greater")):
        result = shift_interval(effects, null=null, alternative=alternative, confidence=0.9)
        expected = stats.wilcoxon(effects - null, method="exact", alternative=alternative).pvalue
        assert result.p_value == pytest.approx(expected, rel=1e-9)
    # The interval is exactly the set of shifts the test does not reject.
    result = shift_interval(effects, confidence=0.9)
    for theta in np.linspace(result.low - 0.5, result.high + 0.5, 41):
        p = shift_interval(effects, null=theta).p_value
        inside = result.low <= theta <= result.high
        assert (p > 0.1) == inside or np.isclose(theta, [result.low, result.high]).any()
    assert result.low <= result.estimate <= result.high
    assert result.estimate == pytest.approx(float(np.median(walsh_averages(effects))))


@pytest.mark.parametrize("seed", range(3))
def test_walsh_order_statistics_and_counts_without_forming_the_averages(seed: int) -> None:
    rng = np.random.default_rng(seed)
    effects = np.sort(rng.standard_t(3, size=int(rng.integers(40, 90))))
    walsh = walsh_averages(effects)
    for index in (0, 1, walsh.size // 3, walsh.size // 2, walsh.size - 1):
        assert walsh_order_statistic(effects, index) == walsh[index]
    for value in (walsh[5], float(np.median(walsh)), -10.0, 10.0):
        assert walsh_count_at_most(effects, value) == int(np.sum(walsh <= value))


def test_above_the_exact_limit_the_test_is_scipys_normal_approximation() -> None:
    rng = np.random.default_rng(77)
    effects = rng.normal(0.05, 1.0, size=EXACT_MAX_PAIRS + 101)
    for null, alternative in ((0.0, "two-sided"), (0.2, "less"), (-0.1, "greater")):
        result = shift_interval(effects, null=null, alternative=alternative)
        expected = stats.wilcoxon(effects - null, method="approx", correction=True, alternative=alternative).pvalue
        assert result.p_value == pytest.approx(expected, rel=1e-6)
    # Estimate and limits are the Walsh averages' order statistics the formed array gives.
    result = shift_interval(effects, confidence=0.95)
    walsh = walsh_averages(effects)
    assert result.estimate == float(np.median(walsh))
    assert result.low in walsh and result.high in walsh
    assert result.low <= result.estimate <= result.high
    # The interval still inverts the test, at the normal approximation's own critical count.
    assert (
        shift_interval(effects, null=result.low - 1e-9).p_value
        < 0.05
        < shift_interval(effects, null=result.low + 1e-9).p_value
    )


def test_direction_matches_the_interval_when_one_run_is_four_times_worse() -> None:
    # The case: b beats a by 5 % in 19 of 20 runs, one run is 4x worse. A mean log ratio says
    # "b is worse" while the ranks say "better"; one statistic cannot say both.
    rng = np.random.default_rng(4242)
    a = rng.lognormal(-4.0, 0.3, size=20)
    b = a * 0.95 * np.exp(rng.normal(0, 0.005, size=20))
    b[7] = 4 * a[7]
    assert np.mean(np.log(b / a)) > 0  # the mean effect points the other way
    result = paired.compare_continuous(a, b, scale="log_ratio", confidence=0.99)
    assert result.high < 0
    assert result.low <= result.effect <= result.high and result.effect == pytest.approx(math.log(0.95), abs=0.01)
    claim = Claim("b is more accurate", "s", "a", "b", "position_rmse", "less", scale="log_ratio")
    (verdict,) = judge(_table(a, b), [claim])
    assert verdict.verdict == "agrees" and verdict.result.high < 0 and verdict.result.effect < 0


def _exact_size(n: int, alpha: float = ALPHA) -> float:
    """The two-sided exact signed-rank test's size: twice the largest lower tail not above alpha / 2."""
    tails = np.cumsum(signed_rank_distribution(n))
    return float(2 * tails[tails <= alpha / 2][-1])


def test_signed_rank_type_one_error_within_two_standard_errors_of_alpha() -> None:
    rng = np.random.default_rng(20261215)
    # Heavy-tailed null differences (Student-t, 3 dof): symmetric about zero, as the null says.
    effects = rng.standard_t(3, size=(SIMULATIONS, 20))
    size = _exact_size(20)
    rejected = np.mean([shift_interval(row).p_value < ALPHA for row in effects])
    assert 0.045 < size <= ALPHA and abs(rejected - size) < TWO_SE


def test_signed_rank_power_at_least_0_8_at_a_shift_of_0_8_standard_deviations() -> None:
    # n = 20, normal differences shifted by 0.8 sd: the paired t test's power is 0.92
    # (noncentral t below); Wilcoxon's efficiency 0.955 puts it near 0.91.
    n, shift = 20, 0.8
    t_power = 1 - stats.nct.cdf(stats.t.ppf(0.975, n - 1), n - 1, shift * math.sqrt(n))
    assert t_power > 0.9
    rng = np.random.default_rng(7)
    effects = rng.normal(shift, 1.0, size=(SIMULATIONS, n))
    assert np.mean([shift_interval(row).rejects for row in effects]) >= 0.8


# ---------------------------------------------------------------- paired success flags
def test_rate_difference_of_ten_wins_out_of_ten_is_exact_and_never_zero_width() -> None:
    # All 10 pairs: other succeeded, baseline failed. Under difference d with the rest of the mass on
    # "only baseline" p_c, P(all 10 favour other) = ((1 + d) / 2)^10 at the least favourable nuisance,
    # so the exact lower limit at level a / 2 is 2 a_half^(1/10) - 1.
    result = rate_difference(np.zeros(10, bool), np.ones(10, bool), confidence=1 - 0.05 / 3)
    expected = 2 * (0.05 / 6) ** 0.1 - 1
    assert (
        result.effect == 1.0 and result.low == pytest.approx(expected, abs=1e-6) and result.high == pytest.approx(1.0)
    )
    same = rate_difference(np.ones(10, bool), np.ones(10, bool))
    assert same.low < 0 < same.high and same.p_value == 1.0


def test_rate_difference_matches_a_brute_force_maximisation_over_the_nuisance() -> None:
    # n = 8, b = 5 only-other, c = 1 only-baseline: P(T >= t_obs) maximised over a 2001-point nuisance grid.
    from filter_zoo.comparisons.judging.paired_flags import ordering

    n, b_obs, c_obs = 8, 5, 1
    baseline = np.array([True] + [False] * 5 + [True, False])
    other = np.array([False] + [True] * 5 + [True, False])
    result = rate_difference(baseline, other)
    brute = 0.0
    t_obs = ordering(b_obs, c_obs, n, 0.0)
    for p_c in np.linspace(0.0, 0.5, 2001):
        tail = sum(
            math.factorial(n)
            / (math.factorial(b) * math.factorial(c) * math.factorial(n - b - c))
            * p_c**b
            * p_c**c
            * (1 - 2 * p_c) ** (n - b - c)
            for b in range(n + 1)
            for c in range(n + 1 - b)
            if ordering(b, c, n, 0.0) >= t_obs - 1e-9
        )
        brute = max(brute, tail)
    assert result.p_value == pytest.approx(min(1.0, 2 * brute), rel=1e-3)
    assert result.low < 5 / 8 - 1 / 8 < result.high


@pytest.mark.slow
def test_rate_difference_covers_at_least_its_level() -> None:
    rng = np.random.default_rng(99)
    n, reps = 20, 300
    for only_baseline, only_other in ((0.05, 0.05), (0.03, 0.23)):
        covered = 0
        for _ in range(reps):
            draw = rng.random(n)
            baseline = (draw < only_baseline) | (draw >= only_baseline + only_other) & (draw < 0.8)
            other = ((draw >= only_baseline) & (draw < only_baseline + only_other)) | (
                draw >= only_baseline + only_other
            ) & (draw < 0.8)
            result = rate_difference(baseline, other)
            covered += result.low <= only_other - only_baseline <= result.high
        # Exact: coverage at least 95 % up to Monte Carlo error (2 SE at 300 reps is 2.5 points).
        assert covered / reps >= 0.95 - 2 * math.sqrt(0.95 * 0.05 / reps)


def test_mcnemar_p_is_the_binomial_on_discordant_pairs() -> None:
    baseline = np.array([True, True, False, False, False, False, True, False])
    other = np.array([True, False, True, True, True, True, True, False])
    # Discordant: 1 only-baseline, 4 only-other -> two-sided binomial(4 of 5, 1/2).
    assert paired.mcnemar_p(baseline, other) == pytest.approx(stats.binomtest(4, 5, 0.5).pvalue)
    assert paired.mcnemar_p(baseline, baseline) == 1.0


def test_holm_matches_the_step_down_rule() -> None:
    adjusted = paired.holm([0.01, 0.04, 0.03, 0.005, math.nan])
    np.testing.assert_allclose(adjusted[:4], [0.03, 0.06, 0.06, 0.02])
    assert math.isnan(adjusted[4])


def test_continuous_comparison_recovers_a_known_log_ratio() -> None:
    rng = np.random.default_rng(3)
    baseline = rng.lognormal(-4.0, 0.5, size=40)
    other = baseline * np.exp(rng.normal(math.log(0.8), 0.05, size=40))  # 20 % smaller, run for run
    result = paired.compare_continuous(baseline, other, scale="log_ratio", metric="rmse")
    assert result.low < math.log(0.8) < result.high and result.high < 0
    assert result.p_value < 1e-6 and result.n == 40 and result.test == "signed-rank"
    with pytest.raises(ValueError, match="positive"):
        paired.compare_continuous(baseline, -other, scale="log_ratio")
    with pytest.raises(ValueError, match="equal length"):
        paired.compare_continuous(baseline, other[:-1])


def test_detectable_effect_is_the_normal_approximation() -> None:
    z = stats.norm.ppf(0.975) + stats.norm.ppf(0.8)
    assert paired.detectable_effect(2.0, 16) == pytest.approx(z * 2.0 / 4.0)
    assert math.isnan(paired.detectable_effect(1.0, 1))


# ---------------------------------------------------------------- verdicts on constructed tables
def _table(a: np.ndarray, b: np.ndarray, lost_a=None, lost_b=None, missing_b=(), scenario: str = "s") -> pd.DataFrame:
    rows = []
    for label, values, lost in (("a", a, lost_a), ("b", b, lost_b)):
        for run, value in enumerate(values):
            if label == "b" and run in missing_b:
                continue
            rows.append(
                {
                    "scenario": scenario,
                    "estimator": label,
                    "run": run,
                    "status": "ok",
                    "position_rmse": value,
                    "lost": bool(lost[run]) if lost is not None else False,
                }
            )
    rows.append({"scenario": scenario, "estimator": "b", "run": 99, "status": "failed", "position_rmse": math.nan})
    return pd.DataFrame(rows)


def test_paired_values_match_runs_and_skip_failed_or_missing_trials() -> None:
    table = _table(np.arange(1.0, 6.0), np.arange(11.0, 16.0), missing_b=(2,))
    a, b, runs = paired.paired_values(table, "s", "a", "b", "position_rmse")
    assert runs.tolist() == [0, 1, 3, 4] and (b - a == 10).all()
    with pytest.raises(ValueError, match="estimator 'c'"):
        paired.paired_values(table, "s", "a", "c", "position_rmse")
    with pytest.raises(ValueError, match="metric 'nope'"):
        paired.paired_values(table, "s", "a", "b", "nope")


def test_superiority_verdicts_agree_and_contradict_at_the_bonferroni_level() -> None:
    rng = np.random.default_rng(1)
    a = rng.lognormal(-4.0, 0.3, size=12)
    b = a * 0.7 * np.exp(rng.normal(0, 0.05, size=12))
    table = _table(a, b)
    lower = Claim("b is more accurate", "s", "a", "b", "position_rmse", "less")
    higher = Claim("b is less accurate", "s", "a", "b", "position_rmse", "greater")
    verdicts = judge(table, [lower, higher], looks=2)
    assert [v.verdict for v in verdicts] == ["agrees", "contradicts"]
    assert verdicts[0].level == pytest.approx(ALPHA / 4) and verdicts[0].result.confidence == pytest.approx(
        1 - ALPHA / 4
    )
    # 12 pairs all one way: exact p = 2 / 2^12.
    assert verdicts[0].result.p_value == pytest.approx(2 / 2**12)
    assert list(verdict_table(verdicts)["verdict"]) == ["agrees", "contradicts"]


def test_non_inferiority_and_equivalence_read_their_margins() -> None:
    rng = np.random.default_rng(2)
    a = rng.lognormal(-4.0, 0.3, size=20)
    margin = math.log(1.1)
    close = a * np.exp(rng.normal(0.0, 0.01, size=20))  # equal within 1 %
    worse = a * 1.3 * np.exp(rng.normal(0.0, 0.01, size=20))  # 30 % worse
    not_worse = Claim(
        "b at most 10 % worse", "s", "a", "b", "position_rmse", "less", "non-inferiority", margin, "log_ratio"
    )
    same = Claim("b within 10 %", "s", "a", "b", "position_rmse", "less", "equivalence", margin, "log_ratio")
    assert [v.verdict for v in judge(_table(a, close), [not_worse, same])] == ["agrees", "agrees"]
    assert [v.verdict for v in judge(_table(a, worse), [not_worse, same])] == ["contradicts", "contradicts"]
    # A one-sided test at the level: its interval is the 1 - 2 level two-sided one.
    (verdict,) = judge(_table(a, close), [not_worse])
    assert verdict.result.confidence == pytest.approx(1 - 2 * ALPHA)
    noisy = a * np.exp(rng.normal(0.0, 0.4, size=20))
    assert judge(_table(a, noisy), [not_worse])[0].verdict == "undecided"


def test_an_interaction_claim_takes_the_difference_of_the_effects_run_by_run() -> None:
    rng = np.random.default_rng(6)
    kalman = rng.lognormal(-4.0, 0.3, size=16)
    # The particle filter is 20 % better under both noises: no interaction, however significant each is.
    particle = kalman * 0.8 * np.exp(rng.normal(0, 0.03, size=16))
    table = pd.concat(
        [_table(kalman, particle, scenario="heavy"), _table(kalman * 1.01, particle * 1.01, scenario="twin")]
    )
    claim = Claim("x", "heavy", "a", "b", "position_rmse", "less", scale="log_ratio", versus="twin")
    assert judge(table, [claim])[0].verdict == "undecided"
    # Only under the heavy-tailed noise does it gain another 15 %: the interaction agrees.
    heavy = _table(kalman, particle * 0.85, scenario="heavy")
    (verdict,) = judge(pd.concat([heavy, _table(kalman, particle, scenario="twin")]), [claim])
    assert verdict.verdict == "agrees" and verdict.result.effect == pytest.approx(math.log(0.85), abs=0.02)


def test_success_claims_use_the_exact_unconditional_interval() -> None:
    lost_a = np.array([True] * 9 + [False] * 3)
    table = _table(np.ones(12), np.ones(12), lost_a=lost_a, lost_b=np.zeros(12, dtype=bool))
    better = Claim("b localises more often", "s", "a", "b", "success", "greater")
    (verdict,) = judge(table, [better])
    assert verdict.verdict == "agrees" and verdict.result.test == "exact-unconditional"
    assert verdict.result.effect == pytest.approx(9 / 12) and verdict.result.low > 0


def test_bad_claims_are_refused_with_the_field_named() -> None:
    with pytest.raises(ValueError, match="claim.direction"):
        Claim("x", "s", "a", "b", "position_rmse", "better")
    with pytest.raises(ValueError, match="claim.margin"):
        Claim("x", "s", "a", "b", "position_rmse", "less", "non-inferiority")
    with pytest.raises(ValueError, match="claim.test"):
        Claim("x", "s", "a", "b", "position_rmse", "less", "bigger")
    with pytest.raises(ValueError, match="alpha"):
        judge(_table(np.ones(3), np.ones(3)), [], alpha=1.5)


def _null_verdict_rate(simulations: int) -> float:
    """Share of null tables (the same estimator twice, up to noise) on which judge takes a side."""
    rng = np.random.default_rng(31)
    claim = Claim("b is more accurate", "s", "a", "b", "position_rmse", "less")
    decided = 0
    for _ in range(simulations):
        a = rng.lognormal(-4.0, 0.3, size=15)
        b = a * np.exp(rng.normal(0.0, 0.2, size=15))
        decided += judge(_table(a, b), [claim])[0].verdict != "undecided"
    return decided / simulations


@pytest.mark.parametrize(
    "simulations", [pytest.param(300, id="quick"), pytest.param(SIMULATIONS, id="full", marks=pytest.mark.slow)]
)
def test_judge_end_to_end_takes_a_side_on_null_tables_at_rate_alpha(simulations: int) -> None:
    # The exact signed-rank test's size at 0.05 with n = 15 (a little below alpha: the statistic is discrete).
    size = _exact_size(15)
    rate = _null_verdict_rate(simulations)
    assert abs(rate - size) < 2 * math.sqrt(size * (1 - size) / simulations)


# ---------------------------------------------------------------- large stores: the asymptotic paths
def test_tangos_variance_is_at_the_restricted_maximum_likelihood() -> None:
    from scipy.optimize import minimize_scalar

    b, c, n = 30, 45, 400
    for delta in (-0.06, -0.02, 0.0, 0.03):

        def negative_log_likelihood(p_c: float, delta: float = delta) -> float:
            p_b = p_c + delta
            return -(b * math.log(p_b) + c * math.log(p_c) + (n - b - c) * math.log(1 - p_b - p_c))

        low = max(0.0, -delta) + 1e-12
        best = minimize_scalar(negative_log_likelihood, bounds=(low, (1 - delta) / 2 - 1e-12), method="bounded")
        p_c = best.x
        expected = (b - c - n * delta) / math.sqrt(n * (2 * p_c + delta * (1 - delta)))
        assert tango_statistic(b, c, n, delta) == pytest.approx(expected, rel=1e-4)


def test_above_the_exact_limit_the_rate_interval_covers_at_its_level() -> None:
    # 400 simulated comparisons of 300 pairs at p_b = 0.04, p_c = 0.09: a 95 % interval's coverage has
    # standard error 0.011, so a correct interval lies above 0.95 - 3 se = 0.917 with probability 0.999.
    rng = np.random.default_rng(20261222)
    n, covered = EXACT_MAX_FLAG_PAIRS * 2, 0
    for _ in range(400):
        outcome = rng.choice(3, size=n, p=[0.04, 0.09, 0.87])
        other, baseline = outcome != 1, outcome != 0
        result = rate_difference(baseline, other, confidence=0.95)
        covered += result.low <= 0.04 - 0.09 <= result.high
    assert covered / 400 >= 0.917
    # With every pair concordant the interval still has width, and the test does not reject.
    same = np.ones(n, dtype=bool)
    result = rate_difference(same, same)
    assert result.low < 0 < result.high and result.p_value == 1.0
