"""Section: position RMSE against step cost per scenario (particle counts as a frontier, the bound as a line)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from filter_zoo.reports.figures import accuracy_cost_figure, family
from filter_zoo.reports.formatting import slug
from filter_zoo.reports.page import Block
from filter_zoo.reports.report_data import ReportData
from filter_zoo.reports.sections.common import figure_block

ID = "accuracy-cost"
TITLE = "Accuracy vs cost"
#: Place on the page (sections are sorted by it).
ORDER = 30
#: Errors, the bound and NEES need ground truth: scenarios replaying a log without it are left out.
NEEDS_TRUTH = True


def scenario_block(context: ReportData, scenario: str) -> Block | None:
    """Accuracy against cost in one scenario: the figure, or ``None`` without a finite RMSE."""
    rows: list[dict[str, Any]] = []
    runs = 0
    for label, row in context.aggregate_rows(scenario):
        if not np.isfinite(row.get("position_rmse", math.nan)):
            continue
        rows.append(
            {
                "label": label,
                "family": family(label),
                "cost": float(row["step_cost_mean"]),
                "rmse": float(row["position_rmse"]),
                "rmse_low": float(row["position_rmse_low"]),
                "rmse_high": float(row["position_rmse_high"]),
                "particles": context.particle_count(label),
            }
        )
        runs = runs or int(row["runs"])  # the caption quotes the first row's run count
    if not rows:
        return None
    bound = context.aggregate.loc[context.aggregate["scenario"] == scenario, "bound_position_rms"]
    value = float(bound.iloc[0]) if len(bound) else math.nan
    figure = accuracy_cost_figure(rows, value, context.palette, f"Accuracy vs cost: {scenario}")
    dashed = " The dashed line is the whole-run Cramer-Rao bound." if math.isfinite(value) else ""
    return figure_block(
        context,
        figure,
        f"accuracy-cost-{slug(scenario)}",
        f"Accuracy vs cost in {scenario} ({runs} runs).{dashed}",
    )


#: The section's opening paragraph (read when the section registry is built).
INTRO = (
    "Position RMSE (mean over runs, 95 % interval) against mean step cost on log axes. Particle filters "
    "are circles labelled with their particle count and joined per family (the cost-accuracy frontier); "
    "Gaussian filters are squares."
)
