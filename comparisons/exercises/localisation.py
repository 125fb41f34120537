"""Exercise 3 (localisation): per-run convergence of the seed particle filter, from a sweep's stored trials."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd


@dataclass(frozen=True)
class ExerciseThree:
    """Exercise 3: the seed particle filter over repeated runs of one scenario.

    Attributes
    ----------
    scenario, label : str
        Where the trials come from.
    trials : list
        :class:`filter_zoo.comparisons.trials.TrialResult` of every successful run, in run order.
    runs : pandas.DataFrame
        One row per run: ``run``, ``convergence time (s)``, ``final error (m)``,
        ``RMSE after convergence (m)``, ``localised``.
    threshold : float
        Convergence threshold on the position error (m).
    """

    scenario: str
    label: str
    trials: list
    runs: pd.DataFrame
    threshold: float


def exercise_three(scenario: str, label: str, trials: Sequence, threshold: float | None = None) -> ExerciseThree:
    """Per-run convergence figures of ``label``'s trials (from a results store)."""
    from filter_zoo.comparisons.metrics import DEFAULT_THRESHOLD

    threshold = DEFAULT_THRESHOLD if threshold is None else float(threshold)
    if not trials:
        raise ValueError(f"trials must hold at least one {label} trial of {scenario}, got none")
    rows = []
    for trial in trials:
        metrics = trial.metrics(threshold=threshold)
        rows.append(
            {
                "run": int(trial.run),
                "convergence time (s)": metrics.convergence_time,
                "final error (m)": metrics.final_error,
                "RMSE after convergence (m)": metrics.position_rmse_converged,
                "localised": not metrics.lost,
            }
        )
    return ExerciseThree(scenario, label, list(trials), pd.DataFrame(rows), threshold)
