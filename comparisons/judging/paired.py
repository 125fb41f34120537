"""Paired comparisons of two estimators on the same recordings.

Every estimator of a sweep runs on the same recordings (the runner simulates
each run once), so two estimators' trials with the same run index form a
pair, and a comparison uses the per-run differences: the recording's own
difficulty cancels, which an overlap of two unpaired intervals ignores.

For a continuous metric (RMSE, cost, NEES) with values ``a_i`` (baseline) and
``b_i`` (other) the per-run effect is either

* the difference ``b_i - a_i`` (``scale="difference"``), or
* the log ratio ``log(b_i / a_i)`` (``scale="log_ratio"``, for positive
  quantities; ``exp`` of the effect reads as "20 % cheaper"),

and estimate, interval and test come from **one statistic**, the Wilcoxon
signed-rank statistic (:mod:`filter_zoo.comparisons.judging.rank_tests`):
the Hodges-Lehmann estimate (the median of the Walsh averages), its exact
distribution-free interval, and the exact p-value of the null shift. A null
outside the interval is exactly a rejection, and the estimate is always
inside it, so direction and significance cannot disagree (a mean with a
bootstrap interval beside a rank test can: one run four times worse moves
the mean across zero while the ranks stay significant). One outlying run
moves the estimate by at most one Walsh average's worth.

For a success / lost flag the effect is the difference of success rates
``mean(b_i) - mean(a_i)`` with the exact unconditional test and interval of
:mod:`filter_zoo.comparisons.judging.paired_flags` (never of zero width).
:func:`mcnemar_p` (the exact conditional test) is kept for the exercises'
table.

Multiple claims: :func:`holm` gives Holm's step-down adjusted p-values; the
report's verdicts use Bonferroni levels instead, so that the interval shown
is the one the decision is taken on (:mod:`filter_zoo.comparisons.judging.verdicts`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import stats

from filter_zoo.comparisons.judging.paired_flags import EXACT_MAX_PAIRS, rate_difference
from filter_zoo.comparisons.judging.rank_tests import shift_interval

#: Scales a paired effect can be measured on.
SCALES = ("difference", "log_ratio", "rate_difference")


@dataclass(frozen=True)
class PairedResult:
    """The paired comparison of ``other`` against ``baseline`` on one metric.

    Attributes
    ----------
    metric : str
    scale : {"difference", "log_ratio", "rate_difference"}
        What ``effect`` measures (see the module docstring); positive means
        ``other`` has the larger value.
    effect, low, high : float
        The paired effect (Hodges-Lehmann, or the difference of rates) and
        its exact interval (one-sided bounds are infinite, or +-1 for rates,
        on the open side).
    p_value : float
        Exact p-value of ``null`` against ``alternative``, from the same statistic.
    n : int
        Pairs used (both trials ok and the metric finite in both).
    test : str
        ``"signed-rank"``, or for flags ``"exact-unconditional"`` (``"tango-score"`` above
        :data:`~filter_zoo.comparisons.judging.paired_flags.EXACT_MAX_PAIRS` pairs).
    spread : float
        Standard deviation of the per-run effects (for the detectable effect).
    confidence : float
        Level of the interval.
    alternative : {"two-sided", "less", "greater"}
    null : float
        The tested effect (0, or a non-inferiority margin on the effect's scale).
    """

    metric: str
    scale: str
    effect: float
    low: float
    high: float
    p_value: float
    n: int
    test: str
    spread: float
    confidence: float
    alternative: str = "two-sided"
    null: float = 0.0

    @property
    def rejects(self) -> bool:
        """Whether the interval excludes ``null`` (the test rejects at ``1 - confidence``)."""
        return not (self.low <= self.null <= self.high)

    def as_dict(self) -> dict[str, float | int | str]:
        """Plain ``{name: value}`` for tables."""
        return asdict(self)


def per_run_effects(baseline: np.ndarray, other: np.ndarray, scale: str, metric: str = "") -> np.ndarray:
    """Per-pair effects (n,) of ``other`` against ``baseline`` on ``scale`` ("difference" or "log_ratio").

    Raises
    ------
    ValueError
        Different lengths, non-finite values, a non-positive value on the log scale, or an unknown scale.
    """
    baseline = np.asarray(baseline, dtype=float)
    other = np.asarray(other, dtype=float)
    if baseline.shape != other.shape or baseline.ndim != 1:
        raise ValueError(f"baseline and other must be 1-d of equal length, got {baseline.shape} and {other.shape}")
    if not (np.isfinite(baseline).all() and np.isfinite(other).all()):
        raise ValueError(f"{metric or 'values'} must be finite in every pair")
    if scale == "log_ratio":
        if (baseline <= 0).any() or (other <= 0).any():
            raise ValueError(f"scale 'log_ratio' needs positive values of {metric or 'the metric'}")
        return np.log(other / baseline)
    if scale == "difference":
        return other - baseline
    raise ValueError(f"scale must be 'difference' or 'log_ratio' for a continuous metric, got {scale!r}")


def compare_effects(
    effects: np.ndarray,
    *,
    scale: str,
    metric: str = "",
    confidence: float = 0.95,
    alternative: str = "two-sided",
    null: float = 0.0,
) -> PairedResult:
    """Hodges-Lehmann estimate, exact interval and test of per-pair effects (n,) (module docstring)."""
    effects = np.asarray(effects, dtype=float)
    shift = shift_interval(effects, null=null, confidence=confidence, alternative=alternative)
    return PairedResult(
        metric=metric,
        scale=scale,
        effect=shift.estimate,
        low=shift.low,
        high=shift.high,
        p_value=shift.p_value,
        n=shift.n,
        test="signed-rank",
        spread=float(np.std(effects, ddof=1)) if effects.size > 1 else math.nan,
        confidence=confidence,
        alternative=alternative,
        null=null,
    )


def compare_continuous(
    baseline: np.ndarray,
    other: np.ndarray,
    *,
    scale: str = "difference",
    metric: str = "",
    confidence: float = 0.95,
    alternative: str = "two-sided",
    null: float = 0.0,
) -> PairedResult:
    """Paired comparison of two continuous samples, both shape (n,), matched by index.

    Parameters
    ----------
    baseline, other : numpy.ndarray, shape (n,)
        Finite values; for ``scale="log_ratio"`` strictly positive.
    scale : {"difference", "log_ratio"}
    metric : str
        Name carried into the result.
    confidence : float
        Level of the interval.
    alternative : {"two-sided", "less", "greater"}
        Whether the effect of ``other`` is tested against ``null`` on both
        sides or one.
    null : float
        The effect under the null (on ``scale``).

    Raises
    ------
    ValueError
        Different lengths, non-finite values, a non-positive value on the log
        scale, or an unknown scale.
    """
    effects = per_run_effects(baseline, other, scale, metric)
    return compare_effects(
        effects, scale=scale, metric=metric, confidence=confidence, alternative=alternative, null=null
    )


def compare_flags(
    baseline: np.ndarray,
    other: np.ndarray,
    *,
    metric: str = "success",
    confidence: float = 0.95,
    alternative: str = "two-sided",
    null: float = 0.0,
) -> PairedResult:
    """Paired comparison of two boolean samples (True = success), both shape (n,): exact unconditional.

    The effect is ``mean(other) - mean(baseline)``, the difference of success
    rates (:func:`~filter_zoo.comparisons.judging.paired_flags.rate_difference`).
    A non-zero ``null`` (a non-inferiority margin) is tested by the interval only:
    its p-value is that of "no difference".
    """
    baseline = np.asarray(baseline, dtype=bool)
    other = np.asarray(other, dtype=bool)
    difference = rate_difference(baseline, other, confidence=confidence, alternative=alternative)
    effects = other.astype(float) - baseline.astype(float)
    return PairedResult(
        metric=metric,
        scale="rate_difference",
        effect=difference.effect,
        low=difference.low,
        high=difference.high,
        p_value=difference.p_value,
        n=difference.n,
        test="exact-unconditional" if difference.n <= EXACT_MAX_PAIRS else "tango-score",
        spread=float(np.std(effects, ddof=1)) if effects.size > 1 else math.nan,
        confidence=confidence,
        alternative=alternative,
        null=null,
    )


def mcnemar_p(baseline: np.ndarray, other: np.ndarray) -> float:
    """Two-sided exact McNemar p-value of paired flags (1 when no pair is discordant)."""
    baseline = np.asarray(baseline, dtype=bool)
    other = np.asarray(other, dtype=bool)
    only_other = int(np.sum(other & ~baseline))
    discordant = only_other + int(np.sum(baseline & ~other))
    if discordant == 0:
        return 1.0
    return float(stats.binomtest(only_other, discordant, 0.5).pvalue)


def mcnemar_rejection_rate(pairs: int, discordance: float, share: float = 0.5, alpha: float = 0.05) -> float:
    """Exact probability that :func:`mcnemar_p` is below ``alpha``: the test's size or power.

    Parameters
    ----------
    pairs : int
        Number of pairs ``n``.
    discordance : float
        Probability that a pair is discordant.
    share : float
        Probability that a discordant pair is one where only ``other``
        succeeded: 1/2 under the null (the rate is then the test's size, below
        ``alpha`` because the binomial is discrete), anything else for power.
    alpha : float

    Notes
    -----
    ``sum_d P(D = d) P(reject | d)`` with ``D ~ Binomial(n, discordance)``
    and, given ``d``, the count ``Binomial(d, share)``.
    """
    rate = 0.0
    for discordant in range(1, pairs + 1):
        counts = np.arange(discordant + 1)
        rejects = np.array([stats.binomtest(int(k), discordant, 0.5).pvalue < alpha for k in counts])
        conditional = stats.binom.pmf(counts[rejects], discordant, share).sum()
        rate += stats.binom.pmf(discordant, pairs, discordance) * conditional
    return float(rate)


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm step-down adjusted p-values, shape (m,), in the input order.

    The ``i``-th smallest p-value is multiplied by ``m - i`` (``i`` from 0),
    the products made non-decreasing in that order and capped at 1; a claim is
    rejected at family-wise level ``alpha`` when its adjusted value is below
    ``alpha``. NaN p-values (claims that could not be tested) stay NaN and do
    not count towards ``m``.
    """
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    tested = np.flatnonzero(np.isfinite(p))
    if tested.size == 0:
        return out
    order = tested[np.argsort(p[tested], kind="stable")]
    scaled = p[order] * (tested.size - np.arange(tested.size))
    out[order] = np.minimum(np.maximum.accumulate(scaled), 1.0)
    return out


def detectable_effect(spread: float, n: int, alpha: float = 0.05, power: float = 0.8) -> float:
    """Smallest mean paired effect a two-sided test at ``alpha`` detects with probability ``power``.

    The normal approximation ``(z_{1 - alpha/2} + z_power) * spread / sqrt(n)``
    with ``spread`` the standard deviation of the per-run effects; NaN for
    fewer than two pairs or an unknown spread. (Wilcoxon's efficiency relative
    to the t test is at least 0.864 for any distribution and 0.955 for normal
    data, so the true detectable effect is at most ~8 % larger.)
    """
    if n < 2 or not math.isfinite(spread):
        return math.nan
    z = stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power)
    return float(z * spread / math.sqrt(n))


# ---------------------------------------------------------------- from a trial table
def paired_values(
    summary: pd.DataFrame, scenario: str, baseline: str, other: str, metric: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Values of ``metric`` for two estimators on the runs both finished, matched by run index.

    Parameters
    ----------
    summary : pandas.DataFrame
        One row per trial (:meth:`~filter_zoo.comparisons.store.ResultsStore.summary`):
        ``scenario``, ``estimator`` (label), ``run``, ``status`` and ``metric``.
    scenario, baseline, other, metric : str

    Returns
    -------
    baseline_values, other_values, runs : numpy.ndarray, shape (n,)
        Only runs where both trials are ``ok`` and both values are finite
        (``success`` is read as ``not lost``, a boolean).

    Raises
    ------
    ValueError
        Naming the scenario, estimator or metric that the table does not hold.
    """
    column = "lost" if metric == "success" else metric
    for name, value, known in (
        ("scenario", scenario, summary.get("scenario", pd.Series(dtype=str)).unique()),
        ("estimator", baseline, summary.get("estimator", pd.Series(dtype=str)).unique()),
        ("estimator", other, summary.get("estimator", pd.Series(dtype=str)).unique()),
    ):
        if value not in set(known):
            raise ValueError(f"{name} {value!r} is not in the trial table (it has {sorted(map(str, known))})")
    if column not in summary:
        raise ValueError(f"metric {metric!r} is not a column of the trial table")
    rows = summary[(summary["scenario"] == scenario) & (summary["status"] == "ok")]
    left = rows[rows["estimator"] == baseline].set_index("run")[column]
    right = rows[rows["estimator"] == other].set_index("run")[column]
    joined = pd.concat([left.rename("a"), right.rename("b")], axis=1, join="inner").sort_index()
    if metric == "success":
        joined = joined.dropna()
        return (
            ~joined["a"].astype(bool).to_numpy(),
            ~joined["b"].astype(bool).to_numpy(),
            joined.index.to_numpy(),
        )
    values = joined.astype(float)
    values = values[np.isfinite(values).all(axis=1)]
    return values["a"].to_numpy(), values["b"].to_numpy(), values.index.to_numpy()


def compare(
    summary: pd.DataFrame,
    scenario: str,
    baseline: str,
    other: str,
    metric: str,
    *,
    scale: str | None = None,
    confidence: float = 0.95,
    alternative: str = "two-sided",
    null: float = 0.0,
) -> PairedResult:
    """Paired comparison of ``other`` against ``baseline`` on ``metric`` in ``scenario``.

    ``metric="success"`` compares success flags; any other metric is
    continuous, on ``scale`` (default ``"log_ratio"`` when every value is
    positive, else ``"difference"``).
    """
    a, b, _ = paired_values(summary, scenario, baseline, other, metric)
    if metric == "success":
        return compare_flags(a, b, metric=metric, confidence=confidence, alternative=alternative, null=null)
    if scale is None:
        scale = "log_ratio" if a.size and (a > 0).all() and (b > 0).all() else "difference"
    return compare_continuous(
        a, b, scale=scale, metric=metric, confidence=confidence, alternative=alternative, null=null
    )
