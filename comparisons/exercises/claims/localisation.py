"""The claims of Exercise 3 (localisation): rate, paired and not-testable rows, and the part (i) links.

The part (i) claims are judged in the report's verdict block; their rows
link to it (anchor ``verdict-<name>``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from filter_zoo.comparisons.exercises.claims.rules import (
    AssignmentClaim,
    PendingPaired,
    finite_mean,
    rate_verdict,
    sci,
)
from filter_zoo.comparisons.judging.paired import compare_continuous

#: The part (i) claims and the anchors of their lines in the verdict block.
PART_I_LINKS = {
    "cost": "A Kalman filter is cheaper than a particle filter (matrix algebra instead of many particles).",
    "truncation": "Truncating the posterior to the valid region and renormalising avoids particle collapse.",
    "non-gaussian": "A particle filter can exploit a known non-Gaussian sensor noise; a Kalman filter cannot.",
    "uniform-prior": "(Implied by the Gaussian prior) a Kalman filter cannot start from no idea where it is.",
}


def _rate_text(rates: Any, arm: str, threshold: float) -> str:
    row = rates.set_index("arm").loc[arm]
    return (
        f"{int(row[f'localised {threshold:g} m'])} of {int(row['runs'])} within {threshold:g} m "
        f"({100 * row[f'rate {threshold:g} m']:.0f} %, Wilson {100 * row[f'Wilson low {threshold:g} m']:.0f} to "
        f"{100 * row[f'Wilson high {threshold:g} m']:.0f} %)"
    )


def localisation_claims(three: Any) -> tuple[list[AssignmentClaim], list[PendingPaired]]:
    """The claims table's Exercise 3 rows, and the paired comparisons they wait for, from the localisation runs ``three``."""
    from filter_zoo.comparisons.exercises.localisation import ASSIGNMENT_THRESHOLD, NEAR_CYLINDER

    rates = three.rates()
    own = three.arms[0].name
    row = rates.set_index("arm").loc[own]
    low, high = row[f"Wilson low {ASSIGNMENT_THRESHOLD:g} m"], row[f"Wilson high {ASSIGNMENT_THRESHOLD:g} m"]
    measured = f"{_rate_text(rates, own, ASSIGNMENT_THRESHOLD)}; {_rate_text(rates, own, 0.2)}"
    quote = '"Repetitions of the experiment lead to consistent convergence of the particle filter."'
    rows = [
        AssignmentClaim(
            f"pf-converges-{name}",
            3,
            "f",
            quote,
            f"{reading}, at the assignment's {ASSIGNMENT_THRESHOLD:g} m",
            measured,
            rate_verdict(low, high, level),
            f"rate: agrees if the Wilson interval lies above {100 * level:.0f} %, contradicts if below",
        )
        for name, reading, level in (
            ("most", "most runs (> 50 %)", 0.5),
            ("nearly-all", "nearly every run (> 90 %)", 0.9),
        )
    ]
    rows.append(
        AssignmentClaim(
            "pf-convergence-slow",
            3,
            "f",
            '"The convergence is sometimes slow."',
            "",
            f"median time to stay within {ASSIGNMENT_THRESHOLD:g} m: {row[f'median convergence {ASSIGNMENT_THRESHOLD:g} m (s)']:.3g} s "
            "over the runs that did",
            "not testable",
            "the assignment gives no speed to compare with",
        )
    )
    rows.append(
        AssignmentClaim(
            "is-valid-offset",
            3,
            "d",
            '"Were we to start the robot at (1,1) instead of (0,0) we would find that our is_valid function would '
            'run into issues."',
            "",
            "this package's particles live in the arena's frame (the offset-arena scenario runs one at (1, 1))",
            "not testable",
            "a statement about the assignment's own code",
        )
    )
    table = three.table()
    mine = table[table["arm"] == own]
    near, away = (mine[f"share below 0.5 m {side} cylinder"].to_numpy(float) for side in ("near", "away"))
    both = np.isfinite(near) & np.isfinite(away)
    pending = [
        PendingPaired(
            AssignmentClaim(
                "error-below-0.5-except-cylinder",
                3,
                "h",
                '"Generally the error is less than 0.5m, except when the robot moves near to the cylinder."',
                f"near = robot within {NEAR_CYLINDER:g} m of the cylinder's surface, after the error first fell below 0.5 m",
                f"share of steps within 0.5 m: near {100 * finite_mean(near[both]):.0f} %, away "
                f"{100 * finite_mean(away[both]):.0f} % (mean over runs)",
                "",
                "paired within runs: the share near the cylinder less than away",
            ),
            compare_continuous(away[both], near[both], metric="share below 0.5 m"),
            "less",
        )
    ]
    soft = "soft validity"
    near_error = "median error near cylinder (m)"
    hard_near, soft_near = (three.column(arm, near_error) for arm in (own, soft))
    pending += [
        PendingPaired(
            AssignmentClaim(
                "soft-validity-near-cylinder",
                3,
                "h",
                '"Only remove particles that are invalid with some probability ... if it will help the stability of '
                'the overall localisation."',
                f"near-cylinder error, invalid particles kept with probability {three.settings['soft_validity']:g}",
                f"median error near the cylinder, mean over runs: hard {sci(finite_mean(hard_near))} m, "
                f"soft {sci(finite_mean(soft_near))} m",
                "",
                "paired on the same recordings: soft less (log ratio)",
            ),
            three.paired_values(own, soft, near_error, scale="log_ratio"),
            "less",
        ),
        PendingPaired(
            AssignmentClaim(
                "soft-validity-success",
                3,
                "h",
                "As above: soft validity helps the stability of the overall localisation.",
                "stability as success at 0.5 m",
                f"hard: {_rate_text(rates, own, ASSIGNMENT_THRESHOLD)}; soft: {_rate_text(rates, soft, ASSIGNMENT_THRESHOLD)}",
                "",
                "paired on the same recordings: soft's success greater",
            ),
            three.paired_flags(own, soft, f"localised {ASSIGNMENT_THRESHOLD:g} m"),
            "greater",
        ),
    ]
    kidnapped = "kidnapped"
    before = three.column(kidnapped, f"localised {ASSIGNMENT_THRESHOLD:g} m before kidnap")
    after = three.column(kidnapped, f"localised {ASSIGNMENT_THRESHOLD:g} m")
    recovery = three.paired_flags(
        f"{kidnapped}:localised {ASSIGNMENT_THRESHOLD:g} m before kidnap",
        kidnapped,
        f"localised {ASSIGNMENT_THRESHOLD:g} m",
    )
    pending.append(
        PendingPaired(
            AssignmentClaim(
                "kidnap-still-localises",
                3,
                "g",
                '"Moving the robot while the simulation is paused and replaying, generally means that the particles '
                'follow the robot and are still localising properly."',
                "teleported to a random valid pose half way, without odometry; success before against after",
                f"localised within 0.5 m just before the kidnap in {int(before.sum())} of {len(before)}, "
                f"at the end in {int(after.sum())}",
                "",
                "paired on the same runs: a significant drop from before to after contradicts; otherwise the rate "
                "rule at 50 % on the success after the kidnap",
            ),
            recovery,
            "greater",
        )
    )
    pending.append(
        PendingPaired(
            AssignmentClaim(
                "kidnap-motion-noise",
                3,
                "g",
                '"I used 30% of the velocity and angular velocity for the standard deviation of movement noise to '
                'balance convergence speed and accuracy" (part (c) used 10 %).',
                "balance as success after a kidnap",
                f"30 %: {_rate_text(rates, kidnapped, ASSIGNMENT_THRESHOLD)}; 10 %: "
                f"{_rate_text(rates, 'kidnapped, 10 % motion noise', ASSIGNMENT_THRESHOLD)}",
                "",
                "paired on the same recordings: 30 %'s success greater than 10 %'s",
            ),
            three.paired_flags("kidnapped, 10 % motion noise", kidnapped, f"localised {ASSIGNMENT_THRESHOLD:g} m"),
            "greater",
        )
    )
    return rows, pending


def part_i_claims() -> list[AssignmentClaim]:
    """The claims table's part (i) rows: each points to the registered claim the report judges."""
    return [
        AssignmentClaim(
            f"part-i-{name}",
            3,
            "i",
            text,
            "",
            "judged in the verdict block",
            "in the verdict block",
            "paired tests across estimators (see the verdict block)",
            link=f"verdict-{name}",
        )
        for name, text in PART_I_LINKS.items()
    ]
