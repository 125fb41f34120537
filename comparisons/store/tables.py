"""The tables of a results directory: one summary row per trial, and the per scenario x estimator aggregate.

The summary's columns are listed in :mod:`filter_zoo.comparisons.store`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from filter_zoo.comparisons.judging.intervals import aggregate as aggregate_summary
from filter_zoo.comparisons.measures.bound import Bound, beaten_reason
from filter_zoo.comparisons.measures.metrics import bound_ratio_terms, ratio_basis
from filter_zoo.estimators.tags import FAMILIES as ESTIMATOR_FAMILIES

#: Above this many successful runs of one estimator in one scenario, a figure that draws every run draws
#: this many of them, evenly spaced in run order (first and last included; see :func:`drawn_runs`).
MAX_DRAWN_RUNS = 200


def drawn_runs(runs: Sequence[int], limit: int = MAX_DRAWN_RUNS) -> list[int]:
    """The runs a figure draws: all of ``runs`` up to ``limit``, else ``limit`` of them evenly spaced in run order.

    Run indices are fixed before any outcome (each run's seeds come from its
    index), so the sample is as representative as the whole; the spacing makes
    it the same for every estimator with the same runs, so per-run pairs stay aligned.
    """
    if len(runs) <= limit:
        return list(runs)
    picks = np.unique(np.round(np.linspace(0, len(runs) - 1, limit)).astype(int))
    return [runs[i] for i in picks]


def summary_table(
    metas: Iterable[dict[str, Any]], bound_of: Callable[[str], Bound | None], config: dict[str, Any]
) -> pd.DataFrame:
    """One row per trial metadata in ``metas``.

    Parameters
    ----------
    metas : iterable of dict
        The checked metadata of each readable trial file.
    bound_of : callable
        ``bound_of(scenario)``: the scenario's bound, or ``None`` (asked once per scenario).
    config : dict
        ``sweep.json`` (``{}`` if none): its scenario tables give the ratio's basis, its
        estimator records the family of trials stored without tags.
    """
    rows = []
    # Per scenario: its bound and the columns that come from it and from its tables (10^5 rows share a few).
    scenarios: dict[str, tuple[Bound | None, dict[str, Any]]] = {}
    scenario_tables = config.get("scenarios", {})
    estimator_records = config.get("estimators", {})
    for meta in metas:
        scenario = meta["scenario"]
        if scenario not in scenarios:
            bound = bound_of(scenario)
            scenarios[scenario] = (
                bound,
                {
                    "bound_position_rms": bound.position_rms if bound is not None else math.nan,
                    "bound_kind": bound.kind if bound is not None else "",
                    "bound_reasons": "; ".join(bound.reasons) if bound is not None else "",
                    "ratio_basis": ratio_basis(scenario_tables.get(scenario, {})),
                },
            )
        bound, bound_columns = scenarios[scenario]
        info, error = meta["info"], meta["error"]
        row: dict[str, Any] = {
            "scenario": scenario,
            "estimator": meta["label"],
            "estimator_name": info.get("estimator", meta["label"]),
            "estimator_spec": info.get("spec", meta["label"]),
            "estimator_family": _stored_family(info, estimator_records.get(meta["label"], {})),
            "run": int(meta["run"]),
            "status": meta["status"],
            "error": error.strip().splitlines()[-1] if error.strip() else "",
        }
        row.update(meta["metrics"] or {})
        row.update(bound_columns)
        if bound is not None:
            row["ratio_rmse"], row["ratio_bound_rms"] = bound_ratio_terms(
                row, bound_columns["ratio_basis"], bound.times, bound.position
            )
        else:
            row["ratio_rmse"] = row["ratio_bound_rms"] = math.nan
        row["rmse_to_bound"] = row["ratio_rmse"] / row["ratio_bound_rms"] if row["ratio_bound_rms"] > 0 else math.nan
        for key, values in meta["diagnostics"].items():
            row[key] = values["final"]
            row[f"{key}_mean"] = values["mean"]
        rows.append(row)
    frame = pd.DataFrame(rows)
    if frame.empty:
        return pd.DataFrame(columns=["scenario", "estimator", "estimator_name", "run", "status", "error"])
    if "lost" in frame:
        frame["lost"] = frame["lost"].astype("boolean")
    return frame.sort_values(["scenario", "estimator", "run"], kind="stable").reset_index(drop=True)


def aggregate_table(summary: pd.DataFrame, confidence: float) -> pd.DataFrame:
    """Per scenario x estimator table (:func:`filter_zoo.comparisons.measures.metrics.aggregate`) with the bound's RMS.

    ``bound_kind`` is ``"bound"`` where the scenario's bound holds
    (:attr:`~filter_zoo.comparisons.measures.bound.Bound.is_bound`) and no
    estimator's ratio to it is below 1 beyond Monte Carlo error (the upper end
    of its ``confidence`` interval below 1), else ``"reference"``;
    ``bound_reasons`` says why (``""`` for a bound, or where there is none).
    """
    if summary.empty:
        return pd.DataFrame(columns=["scenario", "estimator", "runs"])
    if "lost" not in summary:
        summary["lost"] = pd.array([pd.NA] * len(summary), dtype="boolean")
    table = aggregate_summary(summary, confidence)
    by_scenario = summary.groupby("scenario")
    table["bound_position_rms"] = table["scenario"].map(by_scenario["bound_position_rms"].first())
    table["ratio_basis"] = table["scenario"].map(by_scenario["ratio_basis"].first())
    for column in ("bound_kind", "bound_reasons"):
        stored = by_scenario[column].first() if column in summary else pd.Series(dtype=object)
        table[column] = table["scenario"].map(stored).fillna("")
    for scenario, rows in table.groupby("scenario"):
        if "rmse_to_bound_high" not in rows or not (rows["bound_kind"] == "bound").all():
            continue
        beaten = rows[rows["rmse_to_bound_high"].astype(float) < 1.0]
        if len(beaten):
            where = table["scenario"] == scenario
            table.loc[where, "bound_kind"] = "reference"
            table.loc[where, "bound_reasons"] = "; ".join(
                beaten_reason(str(row["estimator"]), float(row["rmse_to_bound"]), float(row["rmse_to_bound_high"]))
                for _, row in beaten.iterrows()
            )
    return table


def _stored_family(info: dict[str, Any], record: dict[str, Any]) -> str:
    """The estimator family stored with a trial (its ``info["tags"]``, else ``sweep.json``'s), or ``"other"``."""
    for tags in (info.get("tags"), record.get("tags")):
        if isinstance(tags, dict) and tags.get("family") in ESTIMATOR_FAMILIES:
            return str(tags["family"])
    return "other"
