"""Section: the assignment's experiments, from stored results only: the table of its claims, then Exercises 1-3.

The three exercises are read from the runs stored beside the sweep
(:func:`filter_zoo.comparisons.exercises.load_exercises`); the claims table is
:func:`filter_zoo.comparisons.exercises.claims.assignment_claims` of them.
Nothing is simulated or integrated here.
"""

from __future__ import annotations

import pandas as pd

from filter_zoo.comparisons import exercises
from filter_zoo.comparisons.exercises.claims import ALPHA, AssignmentClaim, assignment_claims
from filter_zoo.comparisons.sweeps.plan import DEFAULT_SCENARIOS as ASSIGNMENT_SCENARIOS
from filter_zoo.reports.exercise_figures import exercise_one_figures, exercise_three_figures, exercise_two_figures
from filter_zoo.reports.figures import FigureWriter
from filter_zoo.reports.formatting import format_number, table_from_frame
from filter_zoo.reports.page import Block, Cell, Column, Paragraph, Row, Section, Table
from filter_zoo.reports.report_data import ReportData

ID = "experiments"
TITLE = "The assignment's experiments"
#: Place on the page (sections are sorted by it).
ORDER = 90


def build(context: ReportData) -> Section | None:
    """The section: the claims table, then Exercises 1-3 as stored beside the sweep.

    A comparison of the user's own scenarios only (none of the assignment's) without stored exercises
    leaves the section out: the assignment's experiments are not what it is about.
    """
    section = Section(ID, TITLE)
    stored = context.exercises
    if stored is None and not set(context.scenarios) & set(ASSIGNMENT_SCENARIOS):
        return None
    if stored is None:
        section.blocks.append(
            Block(
                "Exercises 1 to 3",
                paragraphs=[
                    Paragraph(
                        "The results directory holds no stored runs of the assignment's exercises; "
                        "`filter-zoo exercises DIR` computes them into it (`filter-zoo report` without DIR does so "
                        "itself).",
                        "contradiction",
                    )
                ],
            )
        )
        return section
    skipped = context.exercises_skipped
    if stored.one is not None and stored.two is not None:
        section.blocks.append(claims_block(stored))
    if stored.one is not None:
        section.blocks.append(_exercise_one_block(stored.one, context.writer))
    if stored.two is not None:
        section.blocks.append(_exercise_two_block(stored.two, context.writer))
    if stored.three is not None:
        section.blocks.append(exercise_three_block(stored.three, context))
    elif not any(line.startswith(("Exercise 3 ", "the exercises ")) for line in skipped):
        section.blocks.append(
            Block(
                "Exercise 3: the assignment's particle filter",
                paragraphs=[
                    Paragraph(
                        "These stored exercises have no Exercise 3 runs (they predate it); "
                        "`filter-zoo exercises DIR` adds them.",
                        "contradiction",
                    )
                ],
            )
        )
    if skipped:
        section.blocks.append(_skipped_block(skipped))
    return section


def _skipped_block(lines: list[str]) -> Block:
    """What could not be shown because its stored files are damaged or missing."""
    return Block(
        "Exercises not shown",
        paragraphs=[
            Paragraph(
                "Stored exercise files are damaged or missing, so these are left out (and the table of the "
                "assignment's claims with them when Exercise 1 or 2 is); `filter-zoo exercises DIR` moves damaged "
                "files aside and computes them again: " + "; ".join(lines),
                "contradiction",
            )
        ],
    )


#: Columns of the claims table, in order.
CLAIM_COLUMNS = ("exercise", "part", "claim", "reading", "measured", "verdict", "rule")


def claims_table(rows: list[AssignmentClaim]) -> Table:
    """The claims as a page table: one row per claim and reading, keyed ``claim-<name>``.

    A part (i) row's verdict cell links to its line in the verdict block
    (anchor ``verdict-<name>``).
    """
    table_rows = []
    for row in rows:
        cells = [
            Cell(str(row.exercise), float(row.exercise), "", "exercise"),
            Cell(f"({row.part})", None, "text", "part"),
            Cell(row.claim, None, "text", "claim"),
            Cell(row.reading, None, "text", "reading"),
            Cell(row.measured, None, "text", "measured"),
            Cell(row.verdict, None, "contradiction" if row.verdict == "contradicts" else "text", "verdict", row.link),
            Cell(row.rule, None, "text", "rule"),
        ]
        table_rows.append(Row(cells, f"claim-{row.name}"))
    columns = [Column(name, "" if name == "exercise" else "text") for name in CLAIM_COLUMNS]
    return Table("assignment-claims", columns, table_rows)


def claims_block(stored: exercises.Exercises) -> Block:
    """The table of the assignment's claims with its rules and a count of verdicts."""
    rows = assignment_claims(stored)
    counts = pd.Series([row.verdict for row in rows]).value_counts()
    tally = ", ".join(f"{int(count)} {word}" for word, count in counts.items())
    return Block(
        "The assignment's claims",
        paragraphs=[
            Paragraph(
                "Each claim the assignment makes about its own experiments, quoted or closely paraphrased, with what "
                "this run measured and a verdict. Where the assignment is ambiguous there is one row per reading. "
                "Exercise 1 and the Braitenberg sign are deterministic: the verdict is the stated comparison of the "
                "computed numbers. Where two settings share recordings (Exercise 2's controllers share starts and "
                "noise streams; Exercise 3's settings share recordings), the verdict comes from a two-sided paired "
                "test (Wilcoxon signed-rank, or exact McNemar for a success flag) with Holm's correction across "
                f"every paired row: agrees when the adjusted p-value is below {ALPHA:g} with the claimed sign, "
                'contradicts with the other sign, undecided otherwise. A success rate against a level ("most '
                'runs") agrees when its 95 % Wilson interval lies above the level and contradicts when it lies '
                "below. The part (i) claims are judged in the verdict block; their rows link there."
            ),
            Paragraph(f"{len(rows)} rows: {tally}."),
        ],
        tables=[claims_table(rows)],
    )


def _exercise_one_block(one: exercises.ExerciseOne, writer: FigureWriter) -> Block:
    """Exercise 1: the integration table, the observed orders and figures 1-6."""
    table = one.table()
    euler = exercises.observed_order(one.select("continuous", "Euler")[-2:])
    rk4 = exercises.observed_order(one.select("continuous", "RK4")[1:3])
    loop = table[table["system"] == "1 Hz loop"].set_index(["method", "dt (s)"])
    adaptive_rk4 = loop.loc[("adaptive RK4", max(exercises.LOOP_STEPS))]
    fixed_rk4 = loop.loc[("RK4", max(exercises.LOOP_STEPS))]
    fixed_euler = loop.loc[("Euler", max(exercises.LOOP_STEPS))]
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
                f"{int(adaptive_rk4['derivative evaluations'])} evaluations: it refines around every jump of the command. "
                f"Fixed Euler at the same step errs {format_number(fixed_euler['final position error (m)'])} m, "
                + (
                    "less than RK4: RK4's midpoint and end stages sample the command of later seconds and weight them "
                    "as if the command were smooth."
                    if fixed_euler["final position error (m)"] < fixed_rk4["final position error (m)"]
                    else "more than RK4."
                )
                + " The uniform steps below 1 s in the table show what step doubling has to beat at equal accuracy "
                "(see the claims table)."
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


def exercise_three_block(three: exercises.ExerciseThree, context: ReportData) -> Block:
    """Exercise 3 as the assignment ran it: the per-setting success table, its cost and figures 12-13."""
    rates = three.rates()
    settings = three.settings
    own = three.arms[0]
    required = exercises.runs_to_separate()
    low, high = exercises.SEPARATED_RATES
    paragraphs = [
        Paragraph(
            f"The assignment's particle filter (pf-seed: the robot's true heading turns each step, as the "
            f"assignment's filter read it from odometry; {own.label} has the course skeleton's 50 particles and "
            f"sigma = 0.8 m) from the assignment's start, the odometry origin (0, 0, 0), with a uniform prior over "
            f"the arena and the Braitenberg drive of Exercise 2: {settings['runs']} runs of {settings['duration']:g} s "
            f"per setting, every setting on the same recordings (seeded, root seed {settings['root_seed']}). "
            f"Localised: the position error within the threshold throughout the last 10 % of the run, at the "
            f"assignment's 0.5 m and at 0.2 m."
        ),
        Paragraph(
            f"{required} runs are the fewest from which 95 % Wilson intervals of a {100 * low:.0f} % and a "
            f"{100 * high:.0f} % success rate never overlap; each setting has {settings['runs']}"
            + (
                " (the heading-source extras fewer: they only sketch the cost of not knowing the true heading)."
                if settings["extra_runs"] < settings["runs"]
                else "."
            )
        ),
        Paragraph(
            "The uniform cloud's mean starts at the arena centre, which is where the robot starts: a convergence "
            "time of 0 means the error never left the threshold. The kidnapped setting teleports the robot to a "
            "random valid pose half way without odometry (part (g)); 10 % motion noise is part (c)'s value, 30 % "
            f"part (g)'s. Soft validity keeps an invalid particle with probability {settings['soft_validity']:g} "
            "(part (h))."
        ),
        Paragraph(
            f"Cost: {format_number(three.cpu_seconds)} CPU seconds in the filters' predict and update calls over "
            f"{len(three.trials)} trials (simulation and process start-up not included; stored, so a second report "
            "reads them without computing)."
        ),
    ]
    formats = {
        column: (lambda v, _: str(int(v)))
        for column in rates.columns
        if column == "runs" or (column.startswith("localised") and "rate" not in column)
    }
    for column in rates.columns:
        if column.startswith(("rate", "Wilson")):
            formats[column] = lambda v, _: f"{100 * float(v):.0f} %"
    return Block(
        "Exercise 3: the assignment's particle filter, as the assignment ran it",
        paragraphs=paragraphs,
        tables=[table_from_frame("exercise3", rates, text_columns=("arm", "estimator"), formats=formats)],
        figures=exercise_three_figures(three, context.writer, context.palette),
    )
