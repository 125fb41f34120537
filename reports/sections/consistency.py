"""Section: run-averaged NEES against the chi-square band."""

from __future__ import annotations

import numpy as np

from filter_zoo.estimators.statistics import nees_band
from filter_zoo.reports.figures import nees_figure
from filter_zoo.reports.formatting import format_number, slug
from filter_zoo.reports.page import Block, Paragraph
from filter_zoo.reports.report_data import MAX_DRAWN_RUNS, ReportData
from filter_zoo.reports.sections.common import figure_block

ID = "consistency"
TITLE = "Consistency"
#: Place on the page (sections are sorted by it).
ORDER = 60
#: Errors, the bound and NEES need ground truth: scenarios replaying a log without it are left out.
NEEDS_TRUTH = True


def scenario_block(context: ReportData, scenario: str) -> Block | None:
    """NEES in one scenario: the share of steps inside the band and the figure (``None`` without trials)."""
    # One variant per family, as in the trajectories: the band is read per curve.
    labels = context.trajectory_labels(scenario)
    times, values = context.per_step(scenario, labels, "nees")
    if not values:
        return None
    figure = nees_figure(times, values, context.palette, f"NEES: {scenario}")
    fractions = []
    for label, nees_values in values.items():
        low, high = nees_band(nees_values.shape[0])
        average = np.nanmean(nees_values, axis=0)
        inside = float(np.mean((average >= low) & (average <= high)))
        fractions.append(f"{label} {format_number(inside * 100)} %")
    return figure_block(
        context,
        figure,
        f"nees-{slug(scenario)}",
        f"Average NEES over time in {scenario}.",
        Paragraph(f"{scenario}: share of steps inside the band: " + ", ".join(fractions) + "."),
    )


#: The section's opening paragraph (read when the section registry is built).
INTRO = (
    "Normalised estimation error squared (3 dof: x, y, heading) averaged over runs (above "
    f"{MAX_DRAWN_RUNS} runs, over {MAX_DRAWN_RUNS} evenly spaced in run order, the band drawn for that count). "
    "A consistent filter "
    "stays inside the shaded band most of the time; above it, the filter is over-confident (its "
    "covariance is too small for its errors); below, it is pessimistic."
)
