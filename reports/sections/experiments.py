"""Section: the assignment's experiments, Exercises 1-3, from stored results only.

Exercises 1-2 are read from the runs stored beside the sweep
(:func:`filter_zoo.comparisons.exercises.load_exercises`); Exercise 3 from the
sweep's own ``pf-seed`` trials. Nothing is simulated or integrated here.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from filter_zoo.comparisons import exercises
from filter_zoo.reports.context import ReportContext
from filter_zoo.reports.exercise_figures import exercise_one_figures, exercise_three_figures, exercise_two_figures
from filter_zoo.reports.figures import FigureWriter
from filter_zoo.reports.formatting import format_number, table_from_frame
from filter_zoo.reports.page import Block, Paragraph, Section

ID = "experiments"
TITLE = "The assignment's experiments"


def build(context: ReportContext) -> Section:
    """The section: Exercises 1-2 as stored beside the sweep, Exercise 3 from its pf-seed trials."""
    section = Section(ID, TITLE)
    stored = context.exercises
    if stored is None:
        section.blocks.append(
            Block(
                "Exercises 1 and 2",
                paragraphs=[
                    Paragraph(
                        "The results directory holds no stored runs of Exercises 1 and 2; "
                        "`filter-zoo exercises DIR` computes them into it (`filter-zoo report` without DIR does so "
                        "itself).",
                        "contradiction",
                    )
                ],
            )
        )
    else:
        section.blocks += [
            _exercise_one_block(stored[0], context.writer),
            _exercise_two_block(stored[1], context.writer),
        ]
    section.blocks.append(exercise_three_block(context))
    return section


def _exercise_one_block(one: exercises.ExerciseOne, writer: FigureWriter) -> Block:
    """Exercise 1: the integration table, the observed orders and figures 1-6."""
    table = one.table()
    euler = exercises.observed_order(one.select("continuous", "Euler")[-2:])
    rk4 = exercises.observed_order(one.select("continuous", "RK4")[1:3])
    loop = table[table["system"] == "1 Hz loop"].set_index(["method", "dt (s)"])
    adaptive_rk4 = loop.loc[("adaptive RK4", max(exercises.LOOP_STEPS))]
    fixed_rk4 = loop.loc[("RK4", max(exercises.LOOP_STEPS))]
    fine_rk4 = table[(table["system"] == "continuous") & (table["method"] == "RK4")].iloc[-1]
    return Block(
        "Exercise 1: integration",
        paragraphs=[
            Paragraph(
                f"Unicycle with u = 1 m/s and w = cos(t) over {one.duration:g} s, integrated with Euler and RK4, "
                f"and with the 1 Hz perception-action loop w = cos(floor t). Errors are final-position distances "
                f"to a solve_ivp (DOP853, rtol = atol = 1e-12) reference, integrated piecewise across the loop's jumps."
            ),
            Paragraph(
                f"Observed order of convergence on the continuous system: Euler {euler:.2f} (dt = 0.1 to 0.01), "
                f"RK4 {rk4:.2f} (dt = 0.5 to 0.1); theory says 1 and 4. RK4 at dt = {fine_rk4['dt (s)']:g} s is "
                f"{format_number(fine_rk4['final position error (m)'])} m off after "
                f"{int(fine_rk4['derivative evaluations'])} evaluations."
            ),
            Paragraph(
                f"On the 1 Hz loop with dt = {max(exercises.LOOP_STEPS):g} s the fixed RK4 step under-samples the "
                f"command ({format_number(fixed_rk4['final position error (m)'])} m error, "
                f"{int(fixed_rk4['derivative evaluations'])} evaluations); adaptive step doubling (tolerance "
                f"{exercises.ADAPTIVE_TOLERANCE:g} m/s) brings it to "
                f"{format_number(adaptive_rk4['final position error (m)'])} m with "
                f"{int(adaptive_rk4['derivative evaluations'])} evaluations: it refines around every jump of the command."
            ),
        ],
        tables=[
            table_from_frame(
                "exercise1",
                table,
                text_columns=("system", "method"),
                formats={"derivative evaluations": lambda v, _: str(int(v))},
            )
        ],
        figures=exercise_one_figures(one, writer),
    )


def _exercise_two_block(two: exercises.ExerciseTwo, writer: FigureWriter) -> Block:
    """Exercise 2: the robustness table, the findings and figures 7-8."""
    summary = two.table()
    return Block(
        "Exercise 2: Braitenberg and rule-based control",
        paragraphs=[
            Paragraph(
                f"Both controllers drive the default arena for {two.duration:g} s; figures 7-8 start at (0, 0, 0). "
                f"The robustness table averages {int(summary['seeds'].iloc[0])} runs per row from uniformly drawn "
                f"valid starts (the same starts and noise streams for both controllers). "
                f"Stuck: moved less than {exercises.STUCK_DISTANCE} m in {exercises.STUCK_WINDOW:g} s; "
                f"smoothness: mean |dw/dt| of the command and mean heading-change rate."
            ),
            *_exercise_two_findings(summary),
        ],
        tables=[
            table_from_frame(
                "exercise2", summary, text_columns=("controller",), formats={"seeds": lambda v, _: str(int(v))}
            )
        ],
        figures=exercise_two_figures(two, writer),
    )


def _exercise_two_findings(summary: pd.DataFrame) -> list[Paragraph]:
    """Sentences comparing the controllers, computed from the robustness table."""
    paragraphs = []
    means = summary.groupby("controller", sort=False).mean(numeric_only=True)
    if len(means) == 2:
        (first, a), (second, b) = means.iterrows()
        for column, what in (
            ("mean |dw/dt| (rad/s^2)", "command change rate"),
            ("mean |dtheta/dt| (rad/s)", "heading-change rate"),
            ("time stuck (s)", "time stuck per run"),
            ("collisions", "collision episodes per run"),
        ):
            if a[column] == b[column]:
                paragraphs.append(Paragraph(f"Both controllers have {format_number(a[column])} {what} on average."))
                continue
            smaller, larger = (first, second) if a[column] < b[column] else (second, first)
            low, high = sorted((a[column], b[column]))
            paragraphs.append(
                Paragraph(
                    f"Averaged over noise levels, the {smaller} controller has the lower {what} "
                    f"({format_number(low)} vs {format_number(high)} for {larger})."
                )
            )
    for controller, group in summary.groupby("controller", sort=False):
        ordered = group.sort_values("range noise sigma (m)")
        low, high = ordered.iloc[0], ordered.iloc[-1]
        paragraphs.append(
            Paragraph(
                f"{controller}: raising the range noise from {low['range noise sigma (m)']:g} m to "
                f"{high['range noise sigma (m)']:g} m changes the command change rate from "
                f"{format_number(low['mean |dw/dt| (rad/s^2)'])} to {format_number(high['mean |dw/dt| (rad/s^2)'])} rad/s^2 "
                f"and the time stuck from {format_number(low['time stuck (s)'])} to {format_number(high['time stuck (s)'])} s."
            )
        )
    return paragraphs


def exercise_three_block(context: ReportContext) -> Block:
    """Exercise 3 from the store's ``pf-seed`` trials (a note when the sweep has none)."""
    block = Block("Exercise 3: the seed particle filter")
    scenario = next(
        (
            name
            for name in ("global", "offset-arena", *context.scenarios)
            if name in context.scenarios and "pf-seed" in context.scenario_labels(name)
        ),
        None,
    )
    if scenario is None:
        block.paragraphs.append(
            Paragraph("The sweep did not run pf-seed, so Exercise 3 is not shown.", "contradiction")
        )
        return block
    runs = context.ok_runs(scenario, "pf-seed")
    trials = [context.trial(scenario, "pf-seed", run) for run in runs]
    result = exercises.exercise_three(scenario, "pf-seed", trials)
    representative = context.representative_run(scenario)
    arena = context.store.recording(scenario, runs[0]).arena
    figures = exercise_three_figures(result, representative, arena, context.writer, context.palette)
    table = result.runs
    converged = np.isfinite(table["convergence time (s)"].astype(float))
    localised = int(table["localised"].sum())
    row = context.aggregate_row(scenario, "pf-seed")
    settings = context.effective_params(scenario, "pf-seed")
    setting_text = ", ".join(f"{key} = {value!r}" for key, value in settings.items())
    block.paragraphs.append(
        Paragraph(
            f"The assignment's particle filter (pf-seed: {setting_text}) in the {scenario} scenario, {len(table)} runs "
            f"from uniformly drawn starts with a uniform prior."
        )
    )
    summary = (
        f"It converged (error below {result.threshold:g} m for the rest of the run) in {int(converged.sum())} "
        f"of {len(table)} runs and was localised at the end in {localised}"
    )
    if row is not None:
        summary += (
            f" (success rate {format_number(row['success_rate'] * 100)} %, 95 % Wilson interval "
            f"{format_number(row['success_low'] * 100)} to {format_number(row['success_high'] * 100)} %)"
        )
    if converged.any():
        summary += (
            f"; median convergence time "
            f"{format_number(float(np.median(table.loc[converged, 'convergence time (s)'])))} s"
        )
    block.paragraphs.append(Paragraph(summary + "."))
    # The assignment's part (f): "repetitions of the experiment lead to consistent convergence".
    if 2 * localised < len(table):
        block.paragraphs.append(
            Paragraph(
                f"The assignment reports consistent convergence over repeated runs; here pf-seed localised in only "
                f"{localised} of {len(table)}, which contradicts it.",
                "contradiction",
            )
        )
    else:
        block.paragraphs.append(
            Paragraph(
                f"This agrees with the assignment's report of consistent convergence over repeated runs "
                f"({localised} of {len(table)} localised)."
            )
        )
    block.tables.append(table_from_frame("exercise3", table, formats={"run": lambda v, _: str(int(v))}))
    block.figures += figures
    return block
