"""Section 6: the assignment's part (i) claims, checked against this run's numbers.

The reference assignment (Exercise 3 part (i)) argues, without measuring, that

1. a Kalman filter is cheaper than a particle filter (matrix algebra instead
   of many particles);
2. truncating the Gaussian to the valid region and renormalising avoids the
   particle filter's collapse problems near obstacles;
3. a particle filter can exploit a known non-Gaussian sensor noise that a
   Kalman filter cannot;
4. (implicitly, by the Gaussian assumption on the prior) a Kalman filter
   cannot represent "no idea where I am", so a uniform prior hurts it.

:func:`findings` turns the aggregate table of a sweep into sentences about
each claim. Every number in a sentence is a value of the aggregate table
(recorded in :attr:`Finding.quotes` so tests can check it), and each finding
says whether the numbers agree with the claim, contradict it, or cannot
decide it (95 % confidence intervals overlap, or the sweep lacks the
estimators or scenarios needed).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from filter_zoo.reports.figures import family

#: Cost column the cost claim is judged on: CPU time (``process_time``) of a predict plus an update,
#: which other processes on a busy machine do not inflate as they do wall time (both are quoted).
COST = "step_cpu_mean"
#: Aggregate column quoted as "times the bound": pooled RMSE over the whole-run bound.
RATIO = "pooled_rmse_to_bound"
#: Estimator families treated as Gaussian (Kalman-type) filters.
KALMAN_FAMILIES = ("ekf", "ukf", "ckf", "enkf")
#: Estimator families treated as particle filters.
PARTICLE_FAMILIES = ("pf", "pf-seed", "amcl")


@dataclass(frozen=True)
class Quote:
    """One number a sentence quotes: ``aggregate[scenario, estimator][column] * scale``.

    Attributes
    ----------
    scenario, estimator, column : str
        Where in the aggregate table the value comes from.
    value : float
        The unscaled aggregate value.
    scale : float
        Display factor (1000 for seconds shown as milliseconds, 100 for percent).
    """

    scenario: str
    estimator: str
    column: str
    value: float
    scale: float = 1.0

    @property
    def text(self) -> str:
        """The value as printed in the sentence."""
        return number(self.value * self.scale)


@dataclass
class Finding:
    """One generated statement about a part (i) claim.

    Attributes
    ----------
    topic : str
        ``"cost"``, ``"accuracy"``, ``"truncation"``, ``"non-gaussian"`` or ``"uniform-prior"``.
    text : str
        The sentence(s), every number taken from :attr:`quotes`.
    verdict : str
        ``"agrees"``, ``"contradicts"``, ``"undecided"`` (intervals overlap),
        ``"measured"`` (a clear difference where the assignment makes no claim)
        or ``"missing"`` (the sweep lacks what the claim needs).
    quotes : list of Quote
    """

    topic: str
    text: str
    verdict: str
    quotes: list[Quote] = field(default_factory=list)


def number(value: float) -> str:
    """Three significant figures, as every part (i) sentence prints numbers."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if math.isinf(value):
        return "inf"
    return f"{value:.3g}"


class _Table:
    """Look-ups into the aggregate table that remember what they quoted."""

    def __init__(self, aggregate: pd.DataFrame) -> None:
        self.frame = aggregate
        self.quotes: list[Quote] = []

    def labels(self, scenario: str, families: Sequence[str]) -> list[str]:
        rows = self.frame[self.frame["scenario"] == scenario]
        return [label for label in rows["estimator"] if family(label) in families]

    def value(self, scenario: str, label: str, column: str) -> float:
        rows = self.frame[(self.frame["scenario"] == scenario) & (self.frame["estimator"] == label)]
        if rows.empty or column not in rows:
            return math.nan
        return float(rows.iloc[0][column])

    def quote(self, scenario: str, label: str, column: str, scale: float = 1.0) -> str:
        quoted = Quote(scenario, label, column, self.value(scenario, label, column), scale)
        self.quotes.append(quoted)
        return quoted.text

    def interval(self, scenario: str, label: str, column: str, scale: float = 1.0) -> str:
        """``"value (95 % CI low-high)"`` with each bound quoted."""
        text = self.quote(scenario, label, column, scale)
        low, high = self.value(scenario, label, f"{column}_low"), self.value(scenario, label, f"{column}_high")
        if math.isnan(low) or math.isnan(high):
            return text
        return (
            f"{text} (95 % CI {self.quote(scenario, label, column + '_low', scale)} to "
            f"{self.quote(scenario, label, column + '_high', scale)})"
        )

    def best(self, scenario: str, labels: Sequence[str], column: str, largest: bool = False) -> str | None:
        values = {label: self.value(scenario, label, column) for label in labels}
        finite = {label: value for label, value in values.items() if math.isfinite(value)}
        if not finite:
            return None
        return (max if largest else min)(finite, key=finite.get)

    def separated(self, scenario: str, first: str, second: str, column: str) -> bool:
        """Whether the 95 % intervals of ``column`` for two labels do not overlap."""
        a_low, a_high = self.value(scenario, first, f"{column}_low"), self.value(scenario, first, f"{column}_high")
        b_low, b_high = self.value(scenario, second, f"{column}_low"), self.value(scenario, second, f"{column}_high")
        if any(math.isnan(v) for v in (a_low, a_high, b_low, b_high)):
            return False
        return a_high < b_low or b_high < a_low


def _pick(scenarios: Sequence[str], preferred: Sequence[str]) -> str | None:
    for name in preferred:
        if name in scenarios:
            return name
    return None


def _truncated(params: Mapping[str, Any] | None) -> bool:
    return bool((params or {}).get("truncate", True))


def findings(aggregate: pd.DataFrame, params: Mapping[str, Mapping[str, Any]] | None = None) -> list[Finding]:
    """Statements about each part (i) claim from an aggregate table.

    Parameters
    ----------
    aggregate : pandas.DataFrame
        :meth:`filter_zoo.comparisons.store.ResultsStore.aggregate` output (columns
        ``scenario``, ``estimator``, ``position_rmse`` with ``_low``/``_high``,
        ``success_rate`` with ``success_low``/``success_high``, ``step_cost_mean``...).
    params : mapping, optional
        Estimator label -> its parameters (to tell ``ekf`` from ``ekf[truncate=False]``).

    Returns
    -------
    list of Finding
        In the order cost, accuracy, truncation, non-Gaussian noise, uniform prior.
    """
    params = dict(params or {})
    scenarios = list(dict.fromkeys(aggregate["scenario"]))
    out = [_cost_and_accuracy(aggregate, scenarios, params)]
    out = [finding for pair in out for finding in pair]
    out.append(_truncation(aggregate, scenarios, params))
    out.append(_non_gaussian(aggregate, scenarios, params))
    out.append(_uniform_prior(aggregate, scenarios, params))
    return out


def _default_kalman(table: _Table, scenario: str, params: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Kalman filters as configured by default (truncation on), for the cost and accuracy claims."""
    return [label for label in table.labels(scenario, KALMAN_FAMILIES) if _truncated(params.get(label))]


def _cost_and_accuracy(aggregate, scenarios, params) -> list[Finding]:
    table = _Table(aggregate)
    scenario = _pick(scenarios, ("tracking", *scenarios))
    kalman = _default_kalman(table, scenario, params) if scenario else []
    particle = table.labels(scenario, PARTICLE_FAMILIES) if scenario else []
    if not kalman or not particle:
        missing = Finding(
            "cost",
            "The sweep has no scenario with both a Kalman and a particle filter, so the cost claim cannot be checked.",
            "missing",
        )
        return [
            missing,
            Finding("accuracy", "Accuracy of Kalman vs particle filters: not measured in this sweep.", "missing"),
        ]
    cheap_k = table.best(scenario, kalman, COST)
    cheap_p = table.best(scenario, particle, COST)
    cost_k = table.value(scenario, cheap_k, COST)
    dear_p = table.best(scenario, particle, COST, largest=True)
    # A fair price comparison is at equal accuracy: the cheapest particle filter whose RMSE is
    # within the cheapest Kalman filter's upper confidence limit.
    limit = table.value(scenario, cheap_k, "position_rmse_high")
    if not math.isfinite(limit):
        limit = table.value(scenario, cheap_k, "position_rmse")
    comparable = [label for label in particle if table.value(scenario, label, "position_rmse") <= limit]
    rival = table.best(scenario, comparable, COST) if comparable else None
    text = (
        f"Cost ({scenario}): the cheapest Kalman filter, {cheap_k}, takes "
        f"{table.interval(scenario, cheap_k, COST, 1000)} ms of CPU per step "
        f"({table.quote(scenario, cheap_k, 'step_cost_mean', 1000)} ms wall) and has position RMSE "
        f"{table.quote(scenario, cheap_k, 'position_rmse')} m; the cheapest particle filter, {cheap_p}, takes "
        f"{table.interval(scenario, cheap_p, COST, 1000)} ms of CPU "
        f"({table.quote(scenario, cheap_p, 'step_cost_mean', 1000)} ms wall) with RMSE "
        f"{table.quote(scenario, cheap_p, 'position_rmse')} m"
    )
    if rival == cheap_p:
        text += f" (within the upper confidence limit of {cheap_k}'s RMSE)"
    if dear_p != cheap_p:
        text += f"; the dearest, {dear_p}, takes {table.quote(scenario, dear_p, COST, 1000)} ms of CPU"
    if rival is not None and rival != cheap_p:
        text += (
            f"; the cheapest particle filter as accurate as {cheap_k}, {rival}, takes "
            f"{table.quote(scenario, rival, COST, 1000)} ms of CPU"
        )
    elif rival is None:
        text += f"; no particle filter reached {cheap_k}'s accuracy"
        rival = cheap_p
    if cost_k < table.value(scenario, rival, COST):
        verdict = "agrees"
        text += ". At comparable accuracy the Kalman filter is cheaper, as the assignment expects."
    else:
        verdict = "contradicts"
        text += (
            ". At comparable accuracy a particle filter is at least as cheap: this contradicts the "
            "assignment's expectation."
        )
    cost = Finding("cost", text, verdict, table.quotes)

    table = _Table(aggregate)
    best_k = table.best(scenario, kalman, "position_rmse")
    best_p = table.best(scenario, particle, "position_rmse")
    text = (
        f"Accuracy ({scenario}): the most accurate Kalman filter, {best_k}, has position RMSE "
        f"{table.interval(scenario, best_k, 'position_rmse')} m ({table.quote(scenario, best_k, RATIO)} "
        f"times the Cramer-Rao bound); the most accurate particle filter, {best_p}, "
        f"{table.interval(scenario, best_p, 'position_rmse')} m ({table.quote(scenario, best_p, RATIO)} "
        f"times the bound)."
    )
    if table.separated(scenario, best_k, best_p, "position_rmse"):
        winner = (
            best_k
            if table.value(scenario, best_k, "position_rmse") < table.value(scenario, best_p, "position_rmse")
            else best_p
        )
        text += f" The intervals do not overlap: {winner} is more accurate here."
    else:
        text += " The intervals overlap: neither is clearly more accurate at this number of runs."
    verdict = "measured" if table.separated(scenario, best_k, best_p, "position_rmse") else "undecided"
    return [cost, Finding("accuracy", text, verdict, table.quotes)]


def _truncation(aggregate, scenarios, params) -> Finding:
    table = _Table(aggregate)
    pairs = []
    for scenario in _ordered(scenarios, ("near-cylinder", "global", "kidnapped", "tracking")):
        labels = table.labels(scenario, KALMAN_FAMILIES)
        for on in labels:
            if not _truncated(params.get(on)):
                continue
            for off in labels:
                if family(off) == family(on) and not _truncated(params.get(off)):
                    pairs.append((scenario, on, off))
    if not pairs:
        return Finding(
            "truncation",
            "The sweep has no Kalman filter both with and without truncation "
            "(e.g. ekf and ekf:truncate=False), so the truncation claim cannot be checked.",
            "missing",
        )
    sentences, verdicts = [], []
    for scenario, on, off in pairs[:3]:
        better_rmse = table.value(scenario, on, "position_rmse") < table.value(scenario, off, "position_rmse")
        sentence = (
            f"Truncation ({scenario}): {on} has position RMSE {table.interval(scenario, on, 'position_rmse')} m "
            f"and success rate {table.quote(scenario, on, 'success_rate', 100)} %; without truncation, {off} has "
            f"{table.interval(scenario, off, 'position_rmse')} m and "
            f"{table.quote(scenario, off, 'success_rate', 100)} %."
        )
        if table.separated(scenario, on, off, "position_rmse"):
            verdicts.append("agrees" if better_rmse else "contradicts")
            sentence += (
                " Truncation clearly helps here."
                if better_rmse
                else " Truncation clearly hurts here, contradicting the assignment's expectation."
            )
        else:
            verdicts.append("undecided")
            sentence += " The intervals overlap: truncation makes no measurable difference here."
        sentences.append(sentence)
    verdict = "contradicts" if "contradicts" in verdicts else "agrees" if "agrees" in verdicts else "undecided"
    return Finding("truncation", " ".join(sentences), verdict, table.quotes)


def _ordered(scenarios: Sequence[str], preferred: Sequence[str]) -> list[str]:
    return [name for name in preferred if name in scenarios] + [name for name in scenarios if name not in preferred]


def _non_gaussian(aggregate, scenarios, params) -> Finding:
    table = _Table(aggregate)
    scenario = _pick(scenarios, ("heavy-tailed",))
    if scenario is None:
        return Finding(
            "non-gaussian",
            "The sweep has no heavy-tailed scenario, so the non-Gaussian claim cannot be checked.",
            "missing",
        )
    kalman = table.labels(scenario, KALMAN_FAMILIES)
    particle = table.labels(scenario, PARTICLE_FAMILIES)
    if not kalman or not particle:
        return Finding("non-gaussian", f"The {scenario} scenario lacks a Kalman or a particle filter.", "missing")
    best_k = table.best(scenario, kalman, "position_rmse")
    best_p = table.best(scenario, particle, "position_rmse")
    text = (
        f"Non-Gaussian noise ({scenario} scenario, range noise as described in section 1): the best particle filter, "
        f"{best_p}, has position RMSE {table.interval(scenario, best_p, 'position_rmse')} m "
        f"({table.quote(scenario, best_p, RATIO)} times the bound); the best Kalman filter, {best_k}, "
        f"{table.interval(scenario, best_k, 'position_rmse')} m ({table.quote(scenario, best_k, RATIO)} "
        f"times the bound)."
    )
    p_better = table.value(scenario, best_p, "position_rmse") < table.value(scenario, best_k, "position_rmse")
    if table.separated(scenario, best_p, best_k, "position_rmse"):
        verdict = "agrees" if p_better else "contradicts"
        text += (
            " The particle filter exploits the noise shape, as the assignment expects."
            if p_better
            else " The Kalman filter is more accurate despite the noise shape: this contradicts the assignment's "
            "expectation."
        )
    else:
        verdict = "undecided"
        text += " The intervals overlap: no measurable advantage from knowing the noise shape at this number of runs."
    return Finding("non-gaussian", text, verdict, table.quotes)


def _uniform_prior(aggregate, scenarios, params) -> Finding:
    table = _Table(aggregate)
    scenario = _pick(scenarios, ("global", "offset-arena"))
    if scenario is None:
        return Finding(
            "uniform-prior",
            "The sweep has no global-localisation scenario, so the uniform-prior claim cannot be checked.",
            "missing",
        )
    kalman = table.labels(scenario, KALMAN_FAMILIES)
    particle = table.labels(scenario, PARTICLE_FAMILIES)
    if not kalman or not particle:
        return Finding("uniform-prior", f"The {scenario} scenario lacks a Kalman or a particle filter.", "missing")
    best_k = table.best(scenario, kalman, "success_rate", largest=True)
    best_p = table.best(scenario, particle, "success_rate", largest=True)
    text = (
        f"Uniform prior ({scenario}): the best Kalman filter, {best_k}, localises in "
        f"{table.quote(scenario, best_k, 'success_rate', 100)} % of runs (95 % CI "
        f"{table.quote(scenario, best_k, 'success_low', 100)} to {table.quote(scenario, best_k, 'success_high', 100)} %); "
        f"the best particle filter, {best_p}, in {table.quote(scenario, best_p, 'success_rate', 100)} % "
        f"({table.quote(scenario, best_p, 'success_low', 100)} to {table.quote(scenario, best_p, 'success_high', 100)} %)."
    )
    k_low, k_high = table.value(scenario, best_k, "success_low"), table.value(scenario, best_k, "success_high")
    p_low, p_high = table.value(scenario, best_p, "success_low"), table.value(scenario, best_p, "success_high")
    if k_high < p_low:
        verdict, tail = "agrees", " The uniform prior hurts the Kalman filters, as expected."
    elif p_high < k_low:
        verdict, tail = (
            "contradicts",
            (
                " The Kalman filter localises more often: this contradicts the expectation "
                "that a uniform prior hurts it."
            ),
        )
    else:
        verdict, tail = "undecided", " The intervals overlap: no measurable difference at this number of runs."
    return Finding("uniform-prior", text + tail, verdict, table.quotes)
