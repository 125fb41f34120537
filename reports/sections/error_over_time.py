"""Section: median and inter-quartile band of the position error over time, with the bound."""

from __future__ import annotations

from filter_zoo.reports.figures import error_over_time_figure
from filter_zoo.reports.formatting import slug
from filter_zoo.reports.page import Block
from filter_zoo.reports.report_data import ReportData
from filter_zoo.reports.sections.common import figure_block

ID = "error-over-time"
TITLE = "Error over time"
#: Place on the page (sections are sorted by it).
ORDER = 40
#: Errors, the bound and NEES need ground truth: scenarios replaying a log without it are left out.
NEEDS_TRUTH = True


def scenario_block(context: ReportData, scenario: str) -> Block | None:
    """Error over time in one scenario: the figure, or ``None`` without successful trials."""
    times, errors = context.per_step(scenario, context.scenario_labels(scenario), "position_errors")
    if not errors:
        return None
    # Every trial of a scenario shares its recordings' kidnap step.
    first = context.ok_trials(scenario, next(iter(errors)))[0]
    kidnap = float(times[first.kidnap_step + 1]) if first.kidnap_step >= 0 else None
    bound = context.bound(scenario)
    figure = error_over_time_figure(
        times,
        errors,
        None if bound is None else bound.position,
        context.palette,
        f"Position error: {scenario}",
        kidnap,
    )
    dashed = " The dashed line is the Cramer-Rao bound on the RMSE at each step." if bound is not None else ""
    return figure_block(
        context, figure, f"error-over-time-{slug(scenario)}", f"Position error over time in {scenario}.{dashed}"
    )


#: The section's opening paragraph (read when the section registry is built).
INTRO = (
    "Position error of every run over time: the line is the median over runs, the band the 25-75 % "
    "quantiles; where a scenario has a Cramer-Rao bound, its figure draws it."
)
