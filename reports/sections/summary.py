"""Section: per scenario, every estimator's headline numbers from the aggregate table; best values highlighted."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from filter_zoo.reports.formatting import format_number, non_default_text, parameters_text, table_from_frame
from filter_zoo.reports.page import Block, Paragraph
from filter_zoo.reports.report_data import ReportData

ID = "summary"
TITLE = "Summary"
#: Place on the page (sections are sorted by it).
ORDER = 20

#: Summary table: displayed column -> (aggregate column, best direction or None, scale for display).
SUMMARY_COLUMNS = {
    "position RMSE (m)": ("position_rmse", "min", 1.0),
    "pooled RMSE (m)": ("position_rmse_pooled", "min", 1.0),
    "ratio to bound": ("pooled_rmse_to_bound", "min", 1.0),
    "success rate (%)": ("success_rate", "max", 100.0),
    "convergence time (s)": ("convergence_time", "min", 1.0),
    "mean step cost (ms)": ("step_cost_mean", "min", 1000.0),
    "p95 step cost (ms)": ("step_cost_p95", "min", 1000.0),
    "mean step CPU (ms)": ("step_cpu_mean", "min", 1000.0),
    "mean NEES": ("mean_nees", None, 1.0),
    "runs": ("runs", None, 1.0),
    "failed": ("failed", None, 1.0),
}
_INTERVALS = {
    "position_rmse": ("position_rmse_low", "position_rmse_high"),
    "success_rate": ("success_low", "success_high"),
    "convergence_time": ("convergence_time_low", "convergence_time_high"),
    "step_cost_mean": ("step_cost_mean_low", "step_cost_mean_high"),
    "step_cpu_mean": ("step_cpu_mean_low", "step_cpu_mean_high"),
}


def scenario_block(context: ReportData, scenario: str) -> Block | None:
    """The summary table of one scenario (``None`` when no estimator has an aggregate row there)."""
    records = []
    for label, row in context.aggregate_rows(scenario):
        stored = context.stored.get(label)
        record = {
            "estimator": label,
            "parameters": non_default_text(stored.non_default if stored is not None else {}),
        }
        for title, (column, _, _) in SUMMARY_COLUMNS.items():
            record[title] = row.get(column, math.nan)
        records.append((record, row))
    if not records:
        return None
    frame = pd.DataFrame([record for record, _ in records])
    rows_by_label = {record["estimator"]: row for record, row in records}

    def full_parameters(_: Any, record: pd.Series) -> str:
        label = record["estimator"]
        stored = context.stored.get(label)
        name = stored.name if stored is not None else label
        return parameters_text(name, context.effective_params(scenario, label))

    def formatter(column: str, scale: float) -> Callable[[Any, pd.Series], str]:
        def show(value: Any, record: pd.Series) -> str:
            if column in ("runs", "failed"):
                return str(int(value))
            text = format_number(float(value) * scale)
            if column in _INTERVALS:
                low_name, high_name = _INTERVALS[column]
                row = rows_by_label[record["estimator"]]
                low, high = row.get(low_name, math.nan), row.get(high_name, math.nan)
                if np.isfinite(low) and np.isfinite(high):
                    text += f" [{format_number(low * scale)}, {format_number(high * scale)}]"
            if column == "convergence_time":
                row = rows_by_label[record["estimator"]]
                converged, runs = row.get("converged_runs", math.nan), row.get("runs", math.nan) - row.get("failed", 0)
                if np.isfinite(converged) and np.isfinite(runs):
                    text += f" ({int(converged)} of {int(runs)} converged)"
            return text

        return show

    formats = {title: formatter(column, scale) for title, (column, _, scale) in SUMMARY_COLUMNS.items()}
    best = {title: direction for title, (_, direction, _) in SUMMARY_COLUMNS.items() if direction}
    table = table_from_frame(
        f"summary-{scenario}",
        frame,
        key="estimator",
        formats=formats,
        best=best,
        text_columns=("estimator", "parameters"),
        details={"parameters": full_parameters},
    )
    description = context.config.get("scenarios", {}).get(scenario, {}).get("description", "")
    bound = context.aggregate.loc[context.aggregate["scenario"] == scenario, "bound_position_rms"]
    bound_text = (
        f" Whole-run position bound: {format_number(float(bound.iloc[0]))} m."
        if len(bound) and np.isfinite(bound.iloc[0])
        else ""
    )
    paragraphs = [Paragraph(f"{description}.{bound_text}".lstrip(".")), *log_notes(context, scenario)]
    return Block(f"Scenario {scenario}", paragraphs, tables=[table])


def log_notes(context: ReportData, scenario: str) -> list[Paragraph]:
    """For a replayed log: what its reference is, what its odometry is, and what its import repaired."""
    try:
        extra = context.store.recording(scenario, context.representative_run(scenario)).extra
    except (ValueError, OSError, KeyError):
        return []
    repairs = extra.get("repairs")
    if not isinstance(repairs, dict):
        return []
    source = str(extra.get("source", "the log")).rsplit("/", 1)[-1]
    reference = (
        "The reference is the log's scan-matched (corrected) trajectory, not a surveyed ground truth: errors are "
        "against the scan matcher, to its accuracy."
        if extra.get("has_truth", True)
        else "The log has no reference trajectory."
    )
    odometry = ""
    if extra.get("odometry_is_reference"):
        odometry = (
            " Its odometry is that same trajectory, so each run replays it with "
            f"{extra.get('odometry_drift_text', 'no drift (drift = false): odometry as good as the reference')}."
        )
    paragraphs = [Paragraph(f"A replayed log ({source}). {reference}{odometry} Import: {repairs.get('summary', '')}.")]
    watched = []
    for label in context.scenario_labels(scenario):
        trials = context.ok_trials(scenario, label)
        counts = [trial.diagnostics for trial in trials if "off_free_space" in trial.diagnostics]
        if not counts:
            continue
        total = {
            name: int(sum(np.nansum(d[name][-1:]) for d in counts))
            for name in ("off_free_space", "left_map", "implausible_jumps")
        }
        steps = sum(2 * (len(d["off_free_space"]) - 1) for d in counts)
        watched.append(
            f"{label}: mean off the map's free space after {total['off_free_space']} of {steps} steps, outside the map "
            f"after {total['left_map']}, {total['implausible_jumps']} implausible jumps ({len(counts)} runs)"
        )
    if watched:
        paragraphs.append(
            Paragraph("How the Gaussian filters fared (predict and update steps): " + "; ".join(watched) + ".")
        )
    return paragraphs


#: The section's opening paragraph (read when the section registry is built).
INTRO = (
    "Means over runs with 95 % intervals in brackets (for positive quantities Cox's interval for a log-normal "
    "mean, which stays positive and covers close to 95 % from 4 runs up; Student-t otherwise); pooled RMSE = root "
    "mean square position error over every step of every run; ratio to bound = pooled RMSE / posterior "
    "Cramer-Rao bound over the same steps (where the prior is uniform or the robot is kidnapped the bound, which "
    "is local, is compared over the converged part of each run only); success = localised (error below the "
    "threshold over the last 10 % of the run) with a Wilson interval; convergence time is the median over the "
    "runs that converged, with their count. Step cost and step CPU are the sweep's own timing of each trial "
    "(wall clock and process CPU of one predict plus one update, under whatever else the machine was doing); "
    "the costs the verdicts use come from the timing pass instead. Parameters: only those that differ from the "
    "defaults (all of them under the fold). Best values per column are highlighted."
)
