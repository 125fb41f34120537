"""The part (i) claims in words: registrations, effects with their intervals, verdicts and their reasons.

Everything decided here was decided in :mod:`filter_zoo.comparisons.judging`;
this module only writes it down.
"""

from __future__ import annotations

import math

from filter_zoo.comparisons.judging import claims as registry
from filter_zoo.comparisons.judging.findings import Finding
from filter_zoo.comparisons.judging.paired import PairedResult
from filter_zoo.reports.formatting import format_number

_TEST_WORDS = {
    "superiority": "superiority, two-sided",
    "non-inferiority": "non-inferiority, one-sided",
    "equivalence": "equivalence (two one-sided tests)",
}
_METRIC_WORDS = {"position_rmse": "position RMSE", "success": "success (localised)"}


def margin_text(finding: Finding) -> str:
    """The registered margin in the claim's own terms (``ratio at most 1.1``...), or ``""``."""
    claim = finding.reading.claim
    if claim.test == "superiority":
        return ""
    if claim.scale == "log_ratio" or claim.metric != "success":
        bound = math.exp(claim.margin)
        return (
            f"margin: ratio within [{format_number(1 / bound)}, {format_number(bound)}]"
            if claim.test == "equivalence"
            else f"margin: ratio at most {format_number(bound)}"
        )
    return f"margin: {format_number(claim.margin * 100)} points"


def registration(finding: Finding) -> str:
    """The reading's registration: pair, scenario(s), metric, test, margin, planned runs."""
    claim = finding.reading.claim
    where = claim.scenario if claim.versus is None else f"{claim.scenario} against {claim.versus} (same runs)"
    parts = [
        f"{claim.other} against {claim.baseline}",
        where,
        _METRIC_WORDS.get(claim.metric, claim.metric) + (" ratio change" if claim.versus else ""),
        _TEST_WORDS[claim.test],
    ]
    margin = margin_text(finding)
    if margin:
        parts.append(margin)
    if finding.reading.cost:
        parts.append("plus the per-step CPU ratio from the interleaved timing pass")
    planning = finding.reading.planning
    parts.append(
        f"planned {finding.planned} runs (80 % power for an effect of {format_number(planning.effect)} with per-run "
        f"spread {format_number(planning.spread)})"
    )
    return "; ".join(parts)


def effect_text(result: PairedResult) -> str:
    """The paired effect with its interval, on a readable scale (ratio, points or difference)."""
    confidence = f"{result.confidence * 100:.3g} %"

    def bound(value: float, scale: str) -> str:
        if not math.isfinite(value):
            return "-" if value < 0 else "+"
        if scale == "log_ratio":
            return format_number(math.exp(value))
        if scale == "rate_difference":
            return format_number(value * 100)
        return format_number(value)

    scale = result.scale
    name = {"log_ratio": "ratio", "rate_difference": "points"}.get(scale, "difference")
    value = bound(result.effect, scale)
    head = f"{name} {value}" if scale != "rate_difference" else f"{value} points"
    return f"{head} [{bound(result.low, scale)}, {bound(result.high, scale)}] ({confidence}, n = {result.n})"


def cost_text(finding: Finding) -> str:
    """The cost part: the per-step CPU ratio from the timing pass, with each estimator's median."""
    if finding.cost is None:
        return ""
    claim = finding.reading.claim
    ratio = finding.cost
    medians = ", ".join(
        f"{label} {format_number(median * 1e3)} ms [{format_number(low * 1e3)}, {format_number(high * 1e3)}]"
        for label, (median, low, high) in finding.costs.items()
    )
    return (
        f"step CPU ratio {claim.other} / {claim.baseline} {format_number(math.exp(ratio.estimate))} "
        f"[{format_number(math.exp(ratio.low))}, {format_number(math.exp(ratio.high))}] "
        f"({ratio.confidence * 100:.3g} %, {ratio.n} interleaved replays; {medians})"
    )


def verdict_line(finding: Finding) -> str:
    """One line: reading, pair, verdict, effect, cost part, reason."""
    claim = finding.reading.claim
    head = f"{finding.reading.reading} ({claim.other} against {claim.baseline}, {claim.scenario})"
    if finding.verdict == "not tested":
        return f"{head}: not tested: {finding.reason}."
    parts = [f"{head}: {finding.verdict.upper()}"]
    if finding.accuracy is not None:
        accuracy = finding.accuracy
        label = "accuracy" if finding.reading.cost else _METRIC_WORDS.get(claim.metric, claim.metric)
        if claim.versus is not None:
            label = (
                f"change of the {claim.other} / {claim.baseline} RMSE ratio from {claim.versus} to {claim.scenario}:"
            )
        parts.append(
            f"{label} {effect_text(accuracy.result)}, p = {format_number(accuracy.result.p_value)} at level {format_number(accuracy.level)}"
        )
    cost = cost_text(finding)
    if cost:
        parts.append(cost)
    if finding.reason:
        parts.append(finding.reason)
    return "; ".join(parts) + "."


def _points(finding: Finding) -> str:
    """``"gsf - pf = -5 points [-20, 10]"``: a success reading's paired difference with its interval."""
    assert finding.accuracy is not None
    result, claim = finding.accuracy.result, finding.reading.claim
    return (
        f"{claim.other} - {claim.baseline} = {format_number(result.effect * 100)} points "
        f"[{format_number(result.low * 100)}, {format_number(result.high * 100)}], {result.n} runs"
    )


def claim_becomes(topic: str, found: list[Finding]) -> str:
    """What the assignment's claim of ``topic`` becomes in the light of its readings (``""`` where nothing is added).

    For the uniform-prior claim: the best-practice reading (``pf`` against a
    single EKF) and the Gaussian-sum reading (``pf`` against a bank of EKFs)
    together say whether the claim is about Kalman filters or about a single
    Gaussian.
    """
    if topic != "uniform-prior":
        return ""
    readings = {finding.key: finding for finding in found}
    single, summed = readings.get("uniform-prior/best-practice"), readings.get("uniform-prior/gaussian-sum")
    if single is None or summed is None or "not tested" in (single.verdict, summed.verdict):
        return ""
    if single.verdict != "agrees":
        return (
            f"A single EKF is not shown to localise less often than the particle filter here ({_points(single)}), "
            "so the claim is not supported for a single Kalman filter either."
        )
    if summed.verdict == "agrees":
        return (
            "The claim stands for a Gaussian sum too: the particle filter still localises more often than a bank of "
            f"EKFs started over the free space ({_points(summed)})."
        )
    if summed.verdict == "contradicts":
        return (
            "The claim becomes: a uniform prior hurts a single Kalman filter, not Kalman filters. A Gaussian sum of "
            f"EKFs started over the free space localises more often than the particle filter ({_points(summed)})."
        )
    return (
        "The claim becomes: a uniform prior hurts a single Kalman filter. A Gaussian sum of EKFs started over the "
        f"free space is not shown to localise less often than the particle filter ({_points(summed)}; "
        f"{summed.reason or 'undecided'})."
    )


def question(topic: str) -> str:
    """The registered claim of ``topic`` in the assignment's words."""
    return next(claim.question for claim in registry.REGISTRY if claim.topic == topic)
