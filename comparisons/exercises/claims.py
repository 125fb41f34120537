"""The reference assignment's claims about its own experiments, each judged on this run's stored exercises.

:func:`assignment_claims` turns the stored :class:`~filter_zoo.comparisons.exercises.Exercises`
into one :class:`AssignmentClaim` per claim: the claim quoted or closely
paraphrased with its exercise and part, how it is read (where the assignment
is ambiguous there is one row per reading), the measured numbers, the verdict
and the rule that gave it. The rules:

* **deterministic** (Exercise 1 and the Braitenberg sign: no randomness, so
  the numbers are exact): the stated comparison of the computed numbers.
* **paired** (Exercise 2 controllers on the same starts and noise streams;
  Exercise 3 arms on the same recordings): a two-sided paired test, Wilcoxon
  signed-rank for a continuous figure and exact McNemar for a success flag
  (:mod:`filter_zoo.comparisons.paired`), Holm-adjusted across every paired
  row of the table; **agrees** when the adjusted p-value is below
  :data:`ALPHA` and the effect has the claimed sign, **contradicts** when it
  is below with the other sign, **undecided** otherwise
  (:func:`filter_zoo.comparisons.verdicts.decide`).
* **rate** (a success rate against a level such as "most runs"): **agrees**
  when the 95 % Wilson interval lies above the level, **contradicts** when it
  lies below, **undecided** when it contains it.
* **kidnap** (part (g)'s "still localising properly" after the robot is
  moved): a significant drop from before the kidnap to the end of the run
  (the paired rule on the same runs) contradicts; otherwise the rate rule at
  50 % on the success after the kidnap (:func:`kidnap_verdict`).
* **not testable**: the claim names no measurable quantity, or concerns the
  assignment's own code; the row says why.

The part (i) claims are judged in the report's verdict block; their rows
link to it (anchor ``verdict-<name>``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from filter_zoo.comparisons.paired import PairedResult, compare_continuous, holm
from filter_zoo.comparisons.verdicts import Claim, decide

#: Family-wise level of the paired rows (Holm across them).
ALPHA = 0.05
#: Verdict words of the table (the part (i) rows say where their verdict is instead).
VERDICTS = ("agrees", "contradicts", "undecided", "not testable")
#: The part (i) claims and the anchors of their lines in the verdict block.
PART_I_LINKS = {
    "cost": "A Kalman filter is cheaper than a particle filter (matrix algebra instead of many particles).",
    "truncation": "Truncating the posterior to the valid region and renormalising avoids particle collapse.",
    "non-gaussian": "A particle filter can exploit a known non-Gaussian sensor noise; a Kalman filter cannot.",
    "uniform-prior": "(Implied by the Gaussian prior) a Kalman filter cannot start from no idea where it is.",
}


@dataclass(frozen=True)
class AssignmentClaim:
    """One row of the claims table.

    Attributes
    ----------
    name : str
        Short identifier (unique in the table).
    exercise : int
    part : str
    claim : str
        Quoted (in quotation marks) or closely paraphrased.
    reading : str
        How the claim is read where the assignment is ambiguous ("" otherwise).
    measured : str
        The numbers this run measured.
    verdict : str
        One of :data:`VERDICTS`, or ``"in the verdict block"`` for a linked part (i) claim.
    rule : str
        How the verdict follows from the numbers.
    link : str
        Anchor id of the line that judges the claim elsewhere on the page ("" if none).
    """

    name: str
    exercise: int
    part: str
    claim: str
    reading: str
    measured: str
    verdict: str
    rule: str
    link: str = ""


def _mean(values: Any) -> float:
    """Mean of the finite values (NaN, without a warning, when there are none)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else math.nan


def _sci(value: float) -> str:
    return f"{value:.2g}" if value != 0 and (abs(value) < 1e-2 or abs(value) >= 1e4) else f"{value:.3g}"


def rate_verdict(low: float, high: float, level: float) -> str:
    """The rate rule: Wilson interval ``(low, high)`` above ``level`` agrees, below contradicts, else undecided."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return "undecided"
    if low > level:
        return "agrees"
    if high < level:
        return "contradicts"
    return "undecided"


def deterministic_verdict(holds: bool, opposite: bool) -> str:
    """``agrees`` if the claimed comparison holds, ``contradicts`` if its opposite does, else ``undecided``."""
    return "agrees" if holds else ("contradicts" if opposite else "undecided")


@dataclass(frozen=True)
class _Paired:
    """A paired row waiting for Holm's adjustment: its result and claimed direction."""

    row: AssignmentClaim
    result: PairedResult
    direction: str  # "less" / "greater": the claimed sign of other - baseline


def paired_verdicts(pending: Sequence[_Paired], alpha: float = ALPHA) -> list[AssignmentClaim]:
    """Holm-adjust the pending paired rows together and decide each (the paired rule)."""
    adjusted = holm([item.result.p_value for item in pending])
    rows = []
    for item, p_adjusted in zip(pending, adjusted):
        claim = Claim(item.row.name, "", "baseline", "other", item.result.metric, item.direction)
        word = decide(claim, item.result, float(p_adjusted), alpha)
        text = (
            f"{item.row.measured}; paired {item.result.test}, n = {item.result.n}, effect "
            f"{_sci(item.result.effect)}, p = {_sci(item.result.p_value)} (Holm {_sci(float(p_adjusted))})"
        )
        rows.append(replace(item.row, measured=text, verdict=word))
    return rows


# ---------------------------------------------------------------- Exercise 1
def _exercise_one(one: Any) -> list[AssignmentClaim]:
    from filter_zoo.comparisons.exercises.integration import ADAPTIVE_TOLERANCE, LOOP_STEPS, observed_order

    rows = []
    euler = one.select("continuous", "Euler")
    rk4 = one.select("continuous", "RK4")
    errors = ", ".join(f"dt = {e.dt:g}: {_sci(e.final_error)} vs {_sci(r.final_error)} m" for e, r in zip(euler, rk4))
    better = [r.final_error < e.final_error for e, r in zip(euler, rk4)]
    rows.append(
        AssignmentClaim(
            "rk4-more-stable",
            1,
            "e",
            '"RK4 integration is clearly more stable than the Euler method, with the plots following the general '
            'path even for a larger step size."',
            "",
            f"final-position error, Euler vs RK4 over {one.duration:g} s: {errors}",
            deterministic_verdict(all(better), not any(better)),
            "deterministic: agrees if RK4 errs less than Euler at every step of figures 1-2, contradicts if more at every step",
        )
    )
    euler_order = observed_order(euler[-2:])
    rk4_order = observed_order(rk4[1:3])
    orders_hold = round(euler_order) == 1 and round(rk4_order) == 4
    rows.append(
        AssignmentClaim(
            "convergence-orders",
            1,
            "e",
            '"Its total accumulated error scales with dt^4" (RK4); Euler\'s "total error scales with dt".',
            "",
            f"observed orders: Euler {euler_order:.2f} (dt = 0.1 to 0.01), RK4 {rk4_order:.2f} (dt = 0.5 to 0.1)",
            deterministic_verdict(orders_hold, not orders_hold),
            "deterministic: agrees if the log-log slopes round to 1 and 4",
        )
    )
    grows = all(a.final_error > b.final_error for a, b in zip(euler, euler[1:]))
    small_worse = euler[-1].final_error > euler[0].final_error
    quote = '"We see that for small time steps the Euler method is very unstable."'
    measured = "Euler final error: " + ", ".join(f"dt = {e.dt:g}: {_sci(e.final_error)} m" for e in euler)
    rows += [
        AssignmentClaim(
            "euler-small-steps-literal",
            1,
            "c",
            quote,
            "as written (small steps unstable)",
            measured,
            deterministic_verdict(small_worse, not small_worse),
            f"deterministic: agrees if Euler at dt = {euler[-1].dt:g} errs more than at dt = {euler[0].dt:g}",
        ),
        AssignmentClaim(
            "euler-small-steps-slip",
            1,
            "c",
            quote,
            "as a slip for large steps (the text goes on about the gradient changing too much between steps)",
            measured,
            deterministic_verdict(grows, small_worse),
            "deterministic: agrees if Euler's error grows with the step at every step",
        ),
    ]
    best_euler = euler[-1]
    as_good = [run for run in rk4 if run.final_error <= best_euler.final_error]
    cheapest = min(as_good, key=lambda run: run.evaluations) if as_good else None
    quote = '"The Euler method requires fewer steps, and thus is more computationally efficient than RK4."'
    rows.append(
        AssignmentClaim(
            "euler-cheaper-per-step",
            1,
            "e",
            quote,
            "per step (one derivative evaluation against four)",
            f"{euler[0].evaluations} vs {rk4[0].evaluations} evaluations at dt = {euler[0].dt:g}",
            deterministic_verdict(euler[0].evaluations < rk4[0].evaluations, euler[0].evaluations > rk4[0].evaluations),
            "deterministic: agrees if Euler uses fewer evaluations at the same step",
        )
    )
    if cheapest is None:
        measured = f"no RK4 step reaches Euler's {_sci(best_euler.final_error)} m at dt = {best_euler.dt:g}"
        verdict = "undecided"
    else:
        measured = (
            f"Euler at dt = {best_euler.dt:g}: {_sci(best_euler.final_error)} m with {best_euler.evaluations} "
            f"evaluations; RK4 at dt = {cheapest.dt:g}: {_sci(cheapest.final_error)} m with {cheapest.evaluations}"
        )
        verdict = deterministic_verdict(
            best_euler.evaluations < cheapest.evaluations, best_euler.evaluations > cheapest.evaluations
        )
    rows.append(
        AssignmentClaim(
            "euler-cheaper-same-accuracy",
            1,
            "e",
            quote,
            "for the same accuracy",
            measured,
            verdict,
            "deterministic: the cheapest RK4 run at least as accurate as Euler's finest; agrees if Euler used fewer evaluations",
        )
    )
    for dt in sorted(LOOP_STEPS, reverse=True):
        fixed_euler = one.select("1 Hz loop", "Euler", (dt,))[0]
        fixed_rk4 = one.select("1 Hz loop", "RK4", (dt,))[0]
        rows.append(
            AssignmentClaim(
                f"loop-rk4-more-robust-dt={dt:g}",
                1,
                "f",
                '"We expect RK4 to be somewhat more robust to these issues than Euler" (under-sampling the 1 Hz loop).',
                f"at dt = {dt:g} s",
                f"final error Euler {_sci(fixed_euler.final_error)} m, RK4 {_sci(fixed_rk4.final_error)} m",
                deterministic_verdict(
                    fixed_rk4.final_error < fixed_euler.final_error, fixed_rk4.final_error > fixed_euler.final_error
                ),
                "deterministic: agrees if RK4 errs less than Euler at this step",
            )
        )
    adaptive_ok = []
    parts = []
    for base in ("Euler", "RK4"):
        for run in one.select("1 Hz loop", f"adaptive {base}"):
            fixed = one.select("1 Hz loop", base, (run.dt,))[0]
            adaptive_ok.append(
                run.final_error <= ADAPTIVE_TOLERANCE * one.duration and run.final_error < fixed.final_error
            )
            parts.append(f"{base} from dt = {run.dt:g}: {_sci(fixed.final_error)} -> {_sci(run.final_error)} m")
    rows.append(
        AssignmentClaim(
            "adaptive-removes-undersampling",
            1,
            "g",
            '"This eliminates the effects of under-sampling."',
            "",
            "fixed -> adaptive final error on the 1 Hz loop: " + "; ".join(parts),
            deterministic_verdict(all(adaptive_ok), not any(adaptive_ok)),
            f"deterministic: agrees if every adaptive run errs less than its fixed step and at most "
            f"tolerance x duration = {ADAPTIVE_TOLERANCE * one.duration:g} m",
        )
    )
    for base in ("Euler", "RK4"):
        words, parts = [], []
        uniform = one.select("1 Hz loop", base)
        for adaptive in one.select("1 Hz loop", f"adaptive {base}"):
            word, text = _adaptive_against_uniform(adaptive, uniform)
            words.append(word)
            parts.append(
                f"from dt = {adaptive.dt:g}: {_sci(adaptive.final_error)} m with {adaptive.evaluations} evaluations; {text}"
            )
        rows.append(
            AssignmentClaim(
                f"adaptive-cheaper-{base.lower()}",
                1,
                "g",
                'Step doubling "does not require a small step size in parts of the integration where this is less '
                'crucial, thus is computationally more efficient than just reducing the step size."',
                f"on {base}, 1 Hz loop",
                f"adaptive {base} " + "; ".join(parts),
                words[0] if len(set(words)) == 1 else "undecided",
                "deterministic, per adaptive run: the cheapest uniform step at least as accurate (or, if none is, "
                "the evaluations the finest two uniform steps extrapolate to at their observed order); agrees if "
                "the adaptive run used fewer evaluations; a split between the runs is undecided",
            )
        )
    return rows


def _adaptive_against_uniform(adaptive: Any, uniform: Sequence[Any]) -> tuple[str, str]:
    """Verdict word and text: does ``adaptive`` use fewer evaluations than uniform steps of its accuracy?"""
    from filter_zoo.comparisons.exercises.integration import observed_order

    as_good = [run for run in uniform if run.final_error <= adaptive.final_error]
    if as_good:
        best = min(as_good, key=lambda run: run.evaluations)
        text = f"uniform at dt = {best.dt:g}: {_sci(best.final_error)} m with {best.evaluations}"
        needed = float(best.evaluations)
    else:
        finest = sorted(uniform, key=lambda run: run.dt)[:2]
        order = observed_order(finest)
        if not order > 0:
            return "undecided", "the uniform steps do not converge"
        # Error ~ dt^order and evaluations ~ 1/dt: evaluations ~ error^(-1/order).
        needed = finest[0].evaluations * (finest[0].final_error / adaptive.final_error) ** (1.0 / order)
        text = (
            f"uniform steps converge at order {order:.2f} ({_sci(finest[0].final_error)} m with "
            f"{finest[0].evaluations} at dt = {finest[0].dt:g}), extrapolated to {_sci(needed)} evaluations"
        )
    return deterministic_verdict(adaptive.evaluations < needed, adaptive.evaluations > needed), text


# ---------------------------------------------------------------- Exercise 2
def _controller_pairs(two: Any, column: str) -> tuple[np.ndarray, np.ndarray]:
    """``column`` of Braitenberg and rule-based runs, matched by noise level and seed."""
    runs = two.runs
    table = runs.pivot_table(index=["range noise sigma (m)", "seed"], columns="controller", values=column)
    return table["Braitenberg"].to_numpy(float), table["rule-based"].to_numpy(float)


def _exercise_two(two: Any) -> tuple[list[AssignmentClaim], list[_Paired]]:
    from filter_zoo.comparisons.exercises.control import STEERING_JUMP
    from filter_zoo.world.controllers import Braitenberg
    from filter_zoo.world.rangefinder import BEAM_NAMES

    pending = []
    smooth = "mean |dw/dt| (rad/s^2)"
    braitenberg, rule = _controller_pairs(two, smooth)
    pending.append(
        _Paired(
            AssignmentClaim(
                "braitenberg-smoother",
                2,
                "c",
                'The Braitenberg controller "follows a smooth trajectory"; the rule-based one\'s "movement is less '
                'smooth".',
                "smoothness as the command's mean change rate",
                f"mean |dw/dt| Braitenberg {_sci(float(np.mean(braitenberg)))}, rule-based "
                f"{_sci(float(np.mean(rule)))} rad/s^2",
                "",
                "paired (same start and noise per pair): rule-based greater",
            ),
            compare_continuous(braitenberg, rule, metric=smooth),
            "greater",
        )
    )
    braitenberg, rule = _controller_pairs(two, "steering jumps (1/min)")
    pending.append(
        _Paired(
            AssignmentClaim(
                "braitenberg-smoother-jumps",
                2,
                "c",
                'The rule-based movement "is less smooth ... due to the discontinuous nature of the transfer function".',
                f"smoothness as abrupt steering: turn command changing by more than {STEERING_JUMP:g} rad/s in one step",
                f"steering jumps per minute Braitenberg {_sci(float(np.mean(braitenberg)))}, rule-based "
                f"{_sci(float(np.mean(rule)))}",
                "",
                "paired: rule-based greater",
            ),
            compare_continuous(braitenberg, rule, metric="steering jumps (1/min)"),
            "greater",
        )
    )
    braitenberg, rule = _controller_pairs(two, "time stuck (s)")
    pending.append(
        _Paired(
            AssignmentClaim(
                "rule-based-more-robust",
                2,
                "c",
                '"The rule based controller on the other hand is more robust, it very rarely ends up stuck."',
                "robustness as time stuck",
                f"time stuck per run Braitenberg {_sci(float(np.mean(braitenberg)))} s, rule-based "
                f"{_sci(float(np.mean(rule)))} s",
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
        _Paired(
            AssignmentClaim(
                "noise-sensitivity",
                2,
                "d",
                'The Braitenberg controller "is not very sensitive to noise"; the rule-based one "is thus sensitive '
                'to noise".',
                f"sensitivity as the change of mean |dw/dt| from {levels[0]:g} m to {levels[-1]:g} m range noise",
                f"mean change Braitenberg {_sci(float(joined[:, 0].mean()))}, rule-based "
                f"{_sci(float(joined[:, 1].mean()))} rad/s^2",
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


# ---------------------------------------------------------------- Exercise 3
def _rate_text(rates: Any, arm: str, threshold: float) -> str:
    row = rates.set_index("arm").loc[arm]
    return (
        f"{int(row[f'localised {threshold:g} m'])} of {int(row['runs'])} within {threshold:g} m "
        f"({100 * row[f'rate {threshold:g} m']:.0f} %, Wilson {100 * row[f'Wilson low {threshold:g} m']:.0f} to "
        f"{100 * row[f'Wilson high {threshold:g} m']:.0f} %)"
    )


def _exercise_three(three: Any) -> tuple[list[AssignmentClaim], list[_Paired]]:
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
        _Paired(
            AssignmentClaim(
                "error-below-0.5-except-cylinder",
                3,
                "h",
                '"Generally the error is less than 0.5m, except when the robot moves near to the cylinder."',
                f"near = robot within {NEAR_CYLINDER:g} m of the cylinder's surface, after the error first fell below 0.5 m",
                f"share of steps within 0.5 m: near {100 * _mean(near[both]):.0f} %, away "
                f"{100 * _mean(away[both]):.0f} % (mean over runs)",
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
        _Paired(
            AssignmentClaim(
                "soft-validity-near-cylinder",
                3,
                "h",
                '"Only remove particles that are invalid with some probability ... if it will help the stability of '
                'the overall localisation."',
                f"near-cylinder error, invalid particles kept with probability {three.settings['soft_validity']:g}",
                f"median error near the cylinder, mean over runs: hard {_sci(_mean(hard_near))} m, "
                f"soft {_sci(_mean(soft_near))} m",
                "",
                "paired on the same recordings: soft less (log ratio)",
            ),
            three.paired_values(own, soft, near_error, scale="log_ratio"),
            "less",
        ),
        _Paired(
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
        _Paired(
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
        _Paired(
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


def kidnap_verdict(paired: str, low: float, high: float) -> str:
    """The kidnap rule: a significant drop from before to after contradicts; otherwise the rate rule at 50 %.

    ``paired`` is the paired rule's word for "after greater than before";
    ``low, high`` the Wilson interval of the success rate after the kidnap
    ("generally ... still localising": most runs).
    """
    if paired == "contradicts":
        return "contradicts"
    return rate_verdict(low, high, 0.5)


def _part_i() -> list[AssignmentClaim]:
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


def assignment_claims(exercises: Any, alpha: float = ALPHA) -> list[AssignmentClaim]:
    """Every row of the claims table, in exercise order (Exercise 3 rows only when it is stored).

    Parameters
    ----------
    exercises : Exercises
        :func:`~filter_zoo.comparisons.exercises.load_exercises`'s result.
    alpha : float
        Family-wise level of the paired rows.
    """
    rows = _exercise_one(exercises.one)
    two_rows, pending = _exercise_two(exercises.two)
    rows += two_rows
    if exercises.three is not None:
        three_rows, three_pending = _exercise_three(exercises.three)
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
        result += _part_i()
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
