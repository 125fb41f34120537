"""Section: median and inter-quartile band of the position error over time, with the bound."""

from __future__ import annotations

import numpy as np

from filter_zoo.reports.context import ReportContext
from filter_zoo.reports.formatting import slug
from filter_zoo.reports.page import Block, Paragraph, Section

ID = "error-over-time"
TITLE = "Error over time"


def build(context: ReportContext) -> Section:
    """The section: median and inter-quartile band of the position error over time, with the bound."""
    from filter_zoo.reports.figures import error_over_time_figure

    section = Section(
        ID,
        TITLE,
        paragraphs=[
            Paragraph(
                "Position error of every run over time: the line is the median over runs, the band the 25-75 % "
                "quantiles; the dashed line is the Cramer-Rao bound on the RMSE at each step."
            )
        ],
    )
    for scenario in context.scenarios:
        errors, times, kidnap = {}, None, None
        for label in context.scenario_labels(scenario):
            runs = context.ok_runs(scenario, label)
            if not runs:
                continue
            trials = [context.trial(scenario, label, run) for run in runs]
            times = trials[0].times
            errors[label] = np.stack([trial.position_errors for trial in trials])
            if trials[0].kidnap_step >= 0:
                kidnap = float(times[trials[0].kidnap_step + 1])
        if not errors:
            continue
        bound = context.bound(scenario)
        figure = error_over_time_figure(
            times,
            errors,
            None if bound is None else bound.position,
            context.palette,
            f"Position error: {scenario}",
            kidnap,
        )
        section.blocks.append(
            Block(
                figures=[
                    context.writer.save(
                        figure, f"error-over-time-{slug(scenario)}", f"Position error over time in {scenario}."
                    )
                ]
            )
        )
    return section
