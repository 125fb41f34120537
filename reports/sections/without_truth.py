"""Section: what can be compared on a log without ground truth.

For scenarios that replay a log with no ground-truth topic, errors, the bound
and NEES do not exist (those sections leave such scenarios out and say so).
This section shows, per estimator, the mean predictive log-likelihood of the
scans under its predicted belief, the share of scans whose NIS lies inside its
95 % chi-square band (Gaussian filters), the step cost, and the pairwise
disagreement between estimators' position estimates over time.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from filter_zoo.comparisons.measures.truth_free import pairwise_disagreement
from filter_zoo.reports.figures import error_over_time_figure
from filter_zoo.reports.formatting import format_number, slug, table_from_frame
from filter_zoo.reports.page import Block, Paragraph, Section
from filter_zoo.reports.report_data import ReportData
from filter_zoo.reports.sections.common import figure_block, per_scenario

ID = "without-truth"
TITLE = "Without ground truth"
#: Place on the page (sections are sorted by it).
ORDER = 70
#: At most this many estimator pairs are drawn (the table covers every estimator).
MAX_PAIRS = 6


def _interval(row: pd.Series, metric: str, scale: float = 1.0) -> str:
    value = float(row.get(metric, math.nan))
    if not math.isfinite(value):
        return "n/a"
    low, high = float(row.get(f"{metric}_low", math.nan)), float(row.get(f"{metric}_high", math.nan))
    text = format_number(value * scale)
    if math.isfinite(low) and math.isfinite(high):
        text += f" [{format_number(low * scale)}, {format_number(high * scale)}]"
    return text


def scenario_block(context: ReportData, scenario: str) -> Block | None:
    """The truth-free scores of one scenario recorded without ground truth (``None`` for the others)."""
    if context.has_truth(scenario):
        return None
    rows = []
    for label, row in context.aggregate_rows(scenario):
        rows.append(
            {
                "estimator": label,
                "runs": int(row.get("runs", 0)),
                "predictive log-likelihood per scan": _interval(row, "predictive_log_likelihood"),
                "NIS in its 95 % band": _interval(row, "nis_in_band", 100.0).replace("n/a", "n/a (not Gaussian)"),
                "step CPU (ms)": _interval(row, "step_cpu_mean", 1000.0),
            }
        )
    if not rows:
        return None
    frame = pd.DataFrame(rows)
    table = table_from_frame(
        f"without-truth-{slug(scenario)}", frame, key="estimator", text_columns=list(frame.columns)
    )
    best = max(
        context.aggregate_rows(scenario),
        key=lambda item: (
            float(item[1].get("predictive_log_likelihood", -math.inf))
            if math.isfinite(float(item[1].get("predictive_log_likelihood", math.nan)))
            else -math.inf
        ),
    )[0]
    paragraphs = [
        Paragraph(
            f"{scenario} replays a log without ground truth, so the sections that need errors leave it out. "
            f"The scans were most likely under {best}'s predicted belief. The log-likelihood scores every "
            "estimator's belief with the same sensor density, so it ranks how well each belief explains the "
            "data; it does not measure distance to the truth, and a filter that is confidently wrong where the "
            "map is ambiguous can still score well."
        )
    ]
    # Pairwise disagreement: per run, the distance between two estimators' means, then median over runs.
    labels = context.scenario_labels(scenario)
    times, means = context.per_step(scenario, labels, "means")
    figures = []
    if times is not None and len(means) > 1:
        runs = min(values.shape[0] for values in means.values())
        curves: dict[str, list[np.ndarray]] = {}
        for run in range(runs):
            for (first, second), distance in pairwise_disagreement({k: v[run] for k, v in means.items()}).items():
                curves.setdefault(f"{first} vs {second}", []).append(distance)
        stacked = {name: np.vstack(values) for name, values in list(curves.items())[:MAX_PAIRS]}
        figure = error_over_time_figure(
            times,
            stacked,
            None,
            context.palette,
            f"Disagreement: {scenario}",
            ylabel="distance between position estimates (m)",
        )
        block = figure_block(
            context,
            figure,
            f"disagreement-{slug(scenario)}",
            f"Pairwise disagreement between estimators over time in {scenario} ({runs} runs).",
        )
        figures = block.figures
    return Block(scenario, paragraphs=paragraphs, tables=[table], figures=figures)


#: The section's opening paragraph (read when the section registry is built).
INTRO = (
    "On a log without ground truth, nothing can say which estimate is right. What can be compared: how likely "
    "each scan is under each filter's predicted belief (its mean log-likelihood per scan, higher is better), "
    "whether a Gaussian filter's innovations are consistent with its covariance (the share of scans whose NIS "
    "lies inside the 95 % chi-square band of its degrees of freedom; near 95 % for a consistent filter), how "
    "far apart the estimators' position estimates are over time, and what each costs."
)


def build(context: ReportData) -> Section | None:
    """The section, only when some scenario was recorded without ground truth (``None`` leaves it out)."""
    if all(context.has_truth(scenario) for scenario in context.scenarios):
        return None
    return per_scenario(context, ID, TITLE, INTRO, scenario_block)
