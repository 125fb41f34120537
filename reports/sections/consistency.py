"""Section: run-averaged NEES against the chi-square band."""

from __future__ import annotations

import numpy as np

from filter_zoo.reports.context import ReportContext
from filter_zoo.reports.formatting import format_number, slug
from filter_zoo.reports.page import Block, Paragraph, Section

ID = "consistency"
TITLE = "Consistency"


def build(context: ReportContext) -> Section:
    """The section: run-averaged NEES against the chi-square band."""
    from filter_zoo.reports.figures import nees_band, nees_figure

    section = Section(
        ID,
        TITLE,
        paragraphs=[
            Paragraph(
                "Normalised estimation error squared (3 dof: x, y, heading) averaged over runs. A consistent filter "
                "stays inside the shaded band most of the time; above it, the filter is over-confident (its "
                "covariance is too small for its errors); below, it is pessimistic."
            )
        ],
    )
    for scenario in context.scenarios:
        values, times = {}, None
        for label in context.trajectory_labels(scenario):
            runs = context.ok_runs(scenario, label)
            if not runs:
                continue
            trials = [context.trial(scenario, label, run) for run in runs]
            times = trials[0].times
            values[label] = np.stack([trial.nees for trial in trials])
        if not values:
            continue
        figure = nees_figure(times, values, context.palette, f"NEES: {scenario}")
        fractions = []
        for label, nees_values in values.items():
            low, high = nees_band(nees_values.shape[0])
            average = np.nanmean(nees_values, axis=0)
            inside = float(np.mean((average >= low) & (average <= high)))
            fractions.append(f"{label} {format_number(inside * 100)} %")
        section.blocks.append(
            Block(
                paragraphs=[Paragraph(f"{scenario}: share of steps inside the band: " + ", ".join(fractions) + ".")],
                figures=[
                    context.writer.save(figure, f"nees-{slug(scenario)}", f"Average NEES over time in {scenario}.")
                ],
            )
        )
    return section
