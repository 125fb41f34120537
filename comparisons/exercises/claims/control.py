"""The claims of Exercise 2 (control): the Braitenberg sign (deterministic) and paired controller rows."""

from __future__ import annotations

from typing import Any

import numpy as np

from filter_zoo.comparisons.exercises.claims.rules import AssignmentClaim, PendingPaired, deterministic_verdict, sci
from filter_zoo.comparisons.judging.paired import compare_continuous


def _controller_pairs(two: Any, column: str) -> tuple[np.ndarray, np.ndarray]:
    """``column`` of Braitenberg and rule-based runs, matched by noise level and seed."""
    runs = two.runs
    table = runs.pivot_table(index=["range noise sigma (m)", "seed"], columns="controller", values=column)
    return table["Braitenberg"].to_numpy(float), table["rule-based"].to_numpy(float)


def control_claims(two: Any) -> tuple[list[AssignmentClaim], list[PendingPaired]]:
    """The claims table's Exercise 2 rows, and the paired comparisons they wait for, from the control runs ``two``."""
    from filter_zoo.comparisons.exercises.control import STEERING_JUMP
    from filter_zoo.world.controllers import Braitenberg
    from filter_zoo.world.sensors.rangefinder import BEAM_NAMES

    pending = []
    smooth = "mean |dw/dt| (rad/s^2)"
    braitenberg, rule = _controller_pairs(two, smooth)
    pending.append(
        PendingPaired(
            AssignmentClaim(
                "braitenberg-smoother",
                2,
                "c",
                'The Braitenberg controller "follows a smooth trajectory"; the rule-based one\'s "movement is less '
                'smooth".',
                "smoothness as the command's mean change rate",
                f"mean |dw/dt| Braitenberg {sci(float(np.mean(braitenberg)))}, rule-based "
                f"{sci(float(np.mean(rule)))} rad/s^2",
                "",
                "paired (same start and noise per pair): rule-based greater",
            ),
            compare_continuous(braitenberg, rule, metric=smooth),
            "greater",
        )
    )
    braitenberg, rule = _controller_pairs(two, "steering jumps (1/min)")
    pending.append(
        PendingPaired(
            AssignmentClaim(
                "braitenberg-smoother-jumps",
                2,
                "c",
                'The rule-based movement "is less smooth ... due to the discontinuous nature of the transfer function".',
                f"smoothness as abrupt steering: turn command changing by more than {STEERING_JUMP:g} rad/s in one step",
                f"steering jumps per minute Braitenberg {sci(float(np.mean(braitenberg)))}, rule-based "
                f"{sci(float(np.mean(rule)))}",
                "",
                "paired: rule-based greater",
            ),
            compare_continuous(braitenberg, rule, metric="steering jumps (1/min)"),
            "greater",
        )
    )
    braitenberg, rule = _controller_pairs(two, "time stuck (s)")
    pending.append(
        PendingPaired(
            AssignmentClaim(
                "rule-based-more-robust",
                2,
                "c",
                '"The rule based controller on the other hand is more robust, it very rarely ends up stuck."',
                "robustness as time stuck",
                f"time stuck per run Braitenberg {sci(float(np.mean(braitenberg)))} s, rule-based "
                f"{sci(float(np.mean(rule)))} s",
                "",
                "paired: rule-based less",
            ),
            compare_continuous(braitenberg, rule, metric="time stuck (s)"),
            "less",
        )
    )
    # Sensitivity to noise: how much the command change rate moves between the lowest and highest noise, per seed.
    runs = two.runs
    levels = sorted(runs["range noise sigma (m)"].unique())
    by = runs.pivot_table(index=["controller", "seed"], columns="range noise sigma (m)", values=smooth)
    change = (by[levels[-1]] - by[levels[0]]).abs()
    braitenberg, rule = change.loc["Braitenberg"], change.loc["rule-based"]
    joined = np.array([[braitenberg[seed], rule[seed]] for seed in braitenberg.index if seed in rule.index])
    pending.append(
        PendingPaired(
            AssignmentClaim(
                "noise-sensitivity",
                2,
                "d",
                'The Braitenberg controller "is not very sensitive to noise"; the rule-based one "is thus sensitive '
                'to noise".',
                f"sensitivity as the change of mean |dw/dt| from {levels[0]:g} m to {levels[-1]:g} m range noise",
                f"mean change Braitenberg {sci(float(joined[:, 0].mean()))}, rule-based "
                f"{sci(float(joined[:, 1].mean()))} rad/s^2",
                "",
                "paired over seeds: rule-based's change greater",
            ),
            compare_continuous(joined[:, 0], joined[:, 1], metric="change of mean |dw/dt|"),
            "greater",
        )
    )
    scan = np.full(len(BEAM_NAMES), 3.5)
    scan[BEAM_NAMES.index("right")] = 0.3
    quote = (
        '"If the robot is closer to an obstacle on the right it turns left" (weights a2 = [0, 0.5, -0.5, 0.4, -0.4]).'
    )
    rows = []
    for name, clockwise, reading in (
        (
            "clockwise",
            True,
            "in the assignment's Exercise 3 frame (x += d sin theta, y += d cos theta: clockwise-positive)",
        ),
        ("anticlockwise", False, "in its Exercise 1 frame (x' = u cos theta, theta' = w: anticlockwise-positive)"),
    ):
        _, turn = Braitenberg(clockwise_turn=clockwise)(scan)
        rows.append(
            AssignmentClaim(
                f"braitenberg-sign-{name}",
                2,
                "a",
                quote,
                reading,
                f"obstacle 0.3 m to the right, the others 3.5 m: turn rate {turn:+.3g} rad/s "
                f"({'left' if turn > 0 else 'right'}, anticlockwise-positive)",
                deterministic_verdict(turn > 0, turn < 0),
                "deterministic: agrees if the robot turns left (away from the obstacle)",
            )
        )
    return rows, pending
