"""The claims of Exercise 1 (integration): deterministic rows from the stored integrator runs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from filter_zoo.comparisons.exercises.claims.rules import AssignmentClaim, deterministic_verdict, sci


def integration_claims(one: Any) -> list[AssignmentClaim]:
    """The claims table's Exercise 1 rows, from the integration runs ``one``."""
    from filter_zoo.comparisons.exercises.integration import ADAPTIVE_TOLERANCE, LOOP_STEPS, observed_order

    rows = []
    euler = one.select("continuous", "Euler")
    rk4 = one.select("continuous", "RK4")
    errors = ", ".join(f"dt = {e.dt:g}: {sci(e.final_error)} vs {sci(r.final_error)} m" for e, r in zip(euler, rk4))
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
    measured = "Euler final error: " + ", ".join(f"dt = {e.dt:g}: {sci(e.final_error)} m" for e in euler)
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
        measured = f"no RK4 step reaches Euler's {sci(best_euler.final_error)} m at dt = {best_euler.dt:g}"
        verdict = "undecided"
    else:
        measured = (
            f"Euler at dt = {best_euler.dt:g}: {sci(best_euler.final_error)} m with {best_euler.evaluations} "
            f"evaluations; RK4 at dt = {cheapest.dt:g}: {sci(cheapest.final_error)} m with {cheapest.evaluations}"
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
                f"final error Euler {sci(fixed_euler.final_error)} m, RK4 {sci(fixed_rk4.final_error)} m",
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
            parts.append(f"{base} from dt = {run.dt:g}: {sci(fixed.final_error)} -> {sci(run.final_error)} m")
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
            word, text = adaptive_against_uniform(adaptive, uniform)
            words.append(word)
            parts.append(
                f"from dt = {adaptive.dt:g}: {sci(adaptive.final_error)} m with {adaptive.evaluations} evaluations; {text}"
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


def adaptive_against_uniform(adaptive: Any, uniform: Sequence[Any]) -> tuple[str, str]:
    """Verdict word and text on whether ``adaptive`` uses fewer evaluations than uniform steps of its accuracy."""
    from filter_zoo.comparisons.exercises.integration import observed_order

    as_good = [run for run in uniform if run.final_error <= adaptive.final_error]
    if as_good:
        best = min(as_good, key=lambda run: run.evaluations)
        text = f"uniform at dt = {best.dt:g}: {sci(best.final_error)} m with {best.evaluations}"
        needed = float(best.evaluations)
    else:
        finest = sorted(uniform, key=lambda run: run.dt)[:2]
        order = observed_order(finest)
        if not order > 0:
            return "undecided", "the uniform steps do not converge"
        # Error ~ dt^order and evaluations ~ 1/dt: evaluations ~ error^(-1/order).
        needed = finest[0].evaluations * (finest[0].final_error / adaptive.final_error) ** (1.0 / order)
        text = (
            f"uniform steps converge at order {order:.2f} ({sci(finest[0].final_error)} m with "
            f"{finest[0].evaluations} at dt = {finest[0].dt:g}), extrapolated to {sci(needed)} evaluations"
        )
    return deterministic_verdict(adaptive.evaluations < needed, adaptive.evaluations > needed), text
