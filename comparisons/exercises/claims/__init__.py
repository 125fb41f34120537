"""The reference assignment's claims about its own experiments, each judged on this run's stored exercises.

:func:`assignment_claims` turns the stored :class:`~filter_zoo.comparisons.exercises.Exercises`
into one :class:`AssignmentClaim` per claim: the claim quoted or closely
paraphrased with its exercise and part, how it is read (where the assignment
is ambiguous there is one row per reading), the measured numbers, the verdict
and the rule that gave it.

The rows (the data: each claim, its reading and the numbers it is judged on)
are written per exercise, in :mod:`.integration` (Exercise 1),
:mod:`.control` (Exercise 2) and :mod:`.localisation` (Exercise 3 and the
part (i) links); the rules that judge them (deterministic, paired with
Holm's adjustment across the table, rate, kidnap, not testable) are in
:mod:`.rules`. This module puts the table together.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from filter_zoo.comparisons.exercises.claims.control import control_claims
from filter_zoo.comparisons.exercises.claims.integration import adaptive_against_uniform, integration_claims
from filter_zoo.comparisons.exercises.claims.localisation import PART_I_LINKS, localisation_claims, part_i_claims
from filter_zoo.comparisons.exercises.claims.rules import (
    ALPHA,
    VERDICTS,
    AssignmentClaim,
    PendingPaired,
    deterministic_verdict,
    kidnap_verdict,
    paired_verdicts,
    rate_verdict,
)

__all__ = [
    "ALPHA",
    "LISTED_CLAIMS",
    "PART_I_LINKS",
    "VERDICTS",
    "AssignmentClaim",
    "PendingPaired",
    "adaptive_against_uniform",
    "assignment_claims",
    "deterministic_verdict",
    "kidnap_verdict",
    "paired_verdicts",
    "rate_verdict",
]


def assignment_claims(exercises: Any, alpha: float = ALPHA) -> list[AssignmentClaim]:
    """Every row of the claims table, in exercise order (Exercise 3 rows only when it is stored).

    Parameters
    ----------
    exercises : Exercises
        :func:`~filter_zoo.comparisons.exercises.load_exercises`'s result.
    alpha : float
        Family-wise level of the paired rows.
    """
    rows = integration_claims(exercises.one)
    two_rows, pending = control_claims(exercises.two)
    rows += two_rows
    if exercises.three is not None:
        three_rows, three_pending = localisation_claims(exercises.three)
        rows += three_rows
        pending += three_pending
    decided = {row.name: row for row in paired_verdicts(pending, alpha)}
    if "kidnap-still-localises" in decided:
        row = decided["kidnap-still-localises"]
        rates = exercises.three.rates().set_index("arm").loc["kidnapped"]
        low, high = (rates[f"Wilson {side} 0.5 m"] for side in ("low", "high"))
        decided[row.name] = replace(row, verdict=kidnap_verdict(row.verdict, low, high))
    # Stable: within an exercise part, the rows keep the order they were written in.
    result = sorted([*rows, *decided.values()], key=lambda row: (row.exercise, row.part))
    if exercises.three is not None:
        result += part_i_claims()
    return result


#: Rows the table always has when every exercise is stored (a test checks each is present with a verdict).
LISTED_CLAIMS: tuple[str, ...] = (
    "rk4-more-stable",
    "loop-rk4-more-robust-dt=2",
    "adaptive-cheaper-euler",
    "euler-small-steps-literal",
    "euler-small-steps-slip",
    "braitenberg-smoother",
    "rule-based-more-robust",
    "noise-sensitivity",
    "braitenberg-sign-clockwise",
    "braitenberg-sign-anticlockwise",
    "pf-converges-most",
    "pf-converges-nearly-all",
    "error-below-0.5-except-cylinder",
    "kidnap-still-localises",
    "soft-validity-near-cylinder",
    "soft-validity-success",
    *(f"part-i-{name}" for name in PART_I_LINKS),
)
