"""Accuracy, consistency and cost metrics: per step, per trial, and across seeds.

Definitions (all used by :mod:`filter_zoo.comparisons.store` and the report):

* **position error** ``|| (x, y)_est - (x, y)_true ||`` (m) and **heading
  error** ``wrap(theta_est - theta_true)`` in (-pi, pi] (rad), at every time
  ``t_0 .. t_K`` of the recording (the estimate after the first update is
  compared with ``poses[0]``, after step ``k`` with ``poses[k + 1]``).
* **NEES** ``e^T P^-1 e`` with the 3-dof error ``e`` (heading wrapped). A
  degenerate covariance (a collapsed particle set, say) is regularised as
  ``P + 1e-9 I`` before solving: a filter that claims (near) certainty while
  being wrong then gets the huge NEES it deserves, instead of a pseudo-inverse
  silently ignoring the direction it is wrong in. Non-finite ``P`` gives NaN.
* **convergence time**: elapsed time from ``t_0`` to the first time after
  which the position error stays below ``threshold`` (default 0.2 m) for the
  rest of the run; ``inf`` if the final error is not below it. A NaN error
  (a diverged estimator) counts as not below.
* **lost**: the error is not below ``threshold`` throughout the last
  ``hold_fraction`` (default 10 %) of the run, i.e. the convergence time is
  later than ``(1 - hold_fraction) * duration`` or infinite. "Success" is not
  lost. Requiring a hold (not just one good final step) keeps a filter that
  wanders through the truth by chance from counting as localised.
* **RMSE after convergence**: over the steps from the convergence time on
  (NaN if never converged).
* **step cost**: wall time (``perf_counter``) of one predict plus the
  following update; mean and 95th percentile over the run.

Across seeds, means get **Student-t** confidence intervals
(``scipy.stats.t.interval`` on the standard error): deterministic (no
resampling generator to seed), exact for normal data and well behaved for the
few-run sweeps a laptop affords, where a bootstrap percentile interval is
too narrow. Success rates get **Wilson** score intervals
(``scipy.stats.binomtest(...).proportion_ci(method="wilson")``), which stay
inside [0, 1] and are sensible at 0 or n successes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import stats

from filter_zoo.world.kinematics import wrap_angle

#: Default convergence / lost threshold on the position error (m).
DEFAULT_THRESHOLD = 0.2
#: Default fraction of the run at the end over which a localised filter must stay below the threshold.
DEFAULT_HOLD_FRACTION = 0.1
#: Added to a covariance's diagonal before the NEES solve (m^2 and rad^2).
NEES_REGULARISATION = 1e-9


def position_errors(true_poses: np.ndarray, means: np.ndarray) -> np.ndarray:
    """Euclidean position errors, shape (T,), from true poses and estimate means, both (T, 3)."""
    true_poses = np.asarray(true_poses, dtype=float)
    means = np.asarray(means, dtype=float)
    return np.hypot(means[:, 0] - true_poses[:, 0], means[:, 1] - true_poses[:, 1])


def heading_errors(true_poses: np.ndarray, means: np.ndarray) -> np.ndarray:
    """Signed heading errors wrapped to (-pi, pi], shape (T,)."""
    return np.asarray(wrap_angle(np.asarray(means, dtype=float)[:, 2] - np.asarray(true_poses, dtype=float)[:, 2]))


def pose_errors(true_poses: np.ndarray, means: np.ndarray) -> np.ndarray:
    """Errors ``estimate - truth`` with the heading wrapped, shape (T, 3)."""
    errors = np.asarray(means, dtype=float) - np.asarray(true_poses, dtype=float)
    errors[:, 2] = heading_errors(true_poses, means)
    return errors


def nees(true_poses: np.ndarray, means: np.ndarray, covs: np.ndarray) -> np.ndarray:
    """Normalised estimation error squared, shape (T,), with ``covs`` (T, 3, 3).

    See the module docstring for the regularisation of degenerate covariances.
    Rows with a non-finite mean or covariance give NaN.
    """
    errors = pose_errors(true_poses, means)
    covs = np.asarray(covs, dtype=float)
    finite = np.isfinite(covs).all(axis=(1, 2)) & np.isfinite(errors).all(axis=1)
    out = np.full(len(errors), np.nan)
    if finite.any():
        regularised = covs[finite] + NEES_REGULARISATION * np.eye(3)
        solved = np.linalg.solve(regularised, errors[finite][:, :, None])[:, :, 0]
        out[finite] = np.einsum("ti,ti->t", errors[finite], solved)
    return out


def rms(values: np.ndarray) -> float:
    """Root mean square (NaN for an empty array; NaN entries propagate)."""
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def convergence_index(errors: np.ndarray, threshold: float = DEFAULT_THRESHOLD) -> int | None:
    """First index from which every error is below ``threshold``; ``None`` if the last one is not."""
    below = np.asarray(errors, dtype=float) < threshold  # NaN compares False: a diverged step is not below
    if below.size == 0 or not below[-1]:
        return None
    above = np.flatnonzero(~below)
    return 0 if above.size == 0 else int(above[-1]) + 1


def convergence_time(times: np.ndarray, errors: np.ndarray, threshold: float = DEFAULT_THRESHOLD) -> float:
    """Time (s, from ``times[0]``) after which the error stays below ``threshold``; ``inf`` if never."""
    index = convergence_index(errors, threshold)
    return math.inf if index is None else float(times[index] - times[0])


@dataclass(frozen=True)
class TrialMetrics:
    """The per-trial numbers of one estimator on one recording (see the module docstring)."""

    position_rmse: float
    position_rmse_converged: float
    heading_rmse: float
    final_error: float
    mean_nees: float
    convergence_time: float
    lost: bool
    step_cost_mean: float
    step_cost_p95: float
    step_cpu_mean: float
    predict_cost_mean: float
    update_cost_mean: float

    def as_dict(self) -> dict[str, float | bool]:
        """Plain ``{name: value}`` for JSON and tables."""
        return asdict(self)


def trial_metrics(
    times: np.ndarray,
    true_poses: np.ndarray,
    means: np.ndarray,
    covs: np.ndarray,
    predict_wall: np.ndarray,
    update_wall: np.ndarray,
    predict_cpu: np.ndarray | None = None,
    update_cpu: np.ndarray | None = None,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    hold_fraction: float = DEFAULT_HOLD_FRACTION,
) -> TrialMetrics:
    """Per-trial metrics from per-step arrays.

    Parameters
    ----------
    times : numpy.ndarray, shape (T,)
    true_poses, means : numpy.ndarray, shape (T, 3)
    covs : numpy.ndarray, shape (T, 3, 3)
    predict_wall, update_wall : numpy.ndarray, shape (T,)
        Seconds per call; ``predict_wall[0]`` is NaN (there is no predict
        before the first update) and is ignored, as is ``update_wall[0]``, so
        a step cost is always one predict plus one update.
    predict_cpu, update_cpu : numpy.ndarray, shape (T,), optional
        CPU seconds (``process_time``) per call.
    threshold : float
        Convergence threshold on the position error (m).
    hold_fraction : float
        See "lost" in the module docstring.
    """
    errors = position_errors(true_poses, means)
    headings = heading_errors(true_poses, means)
    index = convergence_index(errors, threshold)
    converged_at = math.inf if index is None else float(times[index] - times[0])
    duration = float(times[-1] - times[0])
    lost = not converged_at <= (1.0 - hold_fraction) * duration
    step_wall = np.asarray(predict_wall, dtype=float)[1:] + np.asarray(update_wall, dtype=float)[1:]
    if predict_cpu is not None and update_cpu is not None:
        step_cpu = np.asarray(predict_cpu, dtype=float)[1:] + np.asarray(update_cpu, dtype=float)[1:]
    else:
        step_cpu = np.full_like(step_wall, np.nan)
    has_steps = step_wall.size > 0
    return TrialMetrics(
        position_rmse=rms(errors),
        position_rmse_converged=math.nan if index is None else rms(errors[index:]),
        heading_rmse=rms(headings),
        final_error=float(errors[-1]),
        mean_nees=float(np.mean(nees(true_poses, means, covs))),
        convergence_time=converged_at,
        lost=bool(lost),
        step_cost_mean=float(np.mean(step_wall)) if has_steps else math.nan,
        step_cost_p95=float(np.percentile(step_wall, 95)) if has_steps else math.nan,
        step_cpu_mean=float(np.mean(step_cpu)) if has_steps else math.nan,
        predict_cost_mean=float(np.mean(np.asarray(predict_wall, dtype=float)[1:])) if has_steps else math.nan,
        update_cost_mean=float(np.mean(np.asarray(update_wall, dtype=float)[1:])) if has_steps else math.nan,
    )


# ---------------------------------------------------------------- across seeds
def mean_interval(values: Iterable[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean and Student-t confidence interval ``(mean, low, high)`` of the finite values.

    One finite value gives ``(value, nan, nan)``; none gives all NaN.
    """
    data = np.asarray(list(values), dtype=float)
    data = data[np.isfinite(data)]
    if data.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(np.mean(data))
    if data.size == 1:
        return mean, math.nan, math.nan
    sem = float(stats.sem(data))
    if sem == 0.0:
        return mean, mean, mean
    low, high = stats.t.interval(confidence, data.size - 1, loc=mean, scale=sem)
    return mean, float(low), float(high)


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float, float]:
    """Success rate and its Wilson score interval ``(rate, low, high)``; all NaN for zero trials."""
    if trials == 0:
        return math.nan, math.nan, math.nan
    interval = stats.binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence, method="wilson")
    return successes / trials, float(interval.low), float(interval.high)


#: Summary columns that :func:`aggregate` averages with a confidence interval.
AGGREGATED_METRICS = (
    "position_rmse",
    "position_rmse_converged",
    "heading_rmse",
    "final_error",
    "mean_nees",
    "convergence_time",
    "rmse_to_bound",
    "step_cost_mean",
    "step_cost_p95",
    "step_cpu_mean",
)


def aggregate(
    summary: pd.DataFrame,
    confidence: float = 0.95,
    by: Sequence[str] = ("scenario", "estimator"),
) -> pd.DataFrame:
    """Per-group means with Student-t intervals and success rates with Wilson intervals.

    Parameters
    ----------
    summary : pandas.DataFrame
        One row per trial with a ``status`` column (``"ok"`` or ``"failed"``),
        a boolean ``lost`` column and the columns of :data:`AGGREGATED_METRICS`
        (missing ones are skipped).
    confidence : float
        Confidence level of every interval.
    by : sequence of str
        Grouping columns.

    Returns
    -------
    pandas.DataFrame
        One row per group: ``runs``, ``failed``, ``success_rate`` with
        ``success_low`` / ``success_high``, and for each metric ``<metric>``,
        ``<metric>_low``, ``<metric>_high``. ``convergence_time`` averages the
        runs that converged (an infinite time has no mean); its share is
        ``converged_rate``. ``position_rmse_pooled`` is the RMS error over all
        runs and steps, ``sqrt(mean(position_rmse^2))``: the quantity the
        Cramer-Rao bound bounds (the mean of per-run RMSEs is smaller, by
        Jensen's inequality).
    """
    rows = []
    for key, group in summary.groupby(list(by), sort=True):
        key = key if isinstance(key, tuple) else (key,)
        row: dict[str, object] = dict(zip(by, key))
        ok = group[group["status"] == "ok"]
        row["runs"] = int(len(group))
        row["failed"] = int(len(group) - len(ok))
        successes = int((~ok["lost"].astype(bool)).sum()) if len(ok) else 0
        row["success_rate"], row["success_low"], row["success_high"] = wilson_interval(successes, len(ok), confidence)
        if "convergence_time" in ok:
            row["converged_rate"] = (
                float(np.isfinite(ok["convergence_time"].astype(float)).mean()) if len(ok) else math.nan
            )
        if "position_rmse" in ok:
            # RMS over every run and step (runs of one scenario have equal length): what the bound bounds.
            squares = ok["position_rmse"].astype(float) ** 2
            row["position_rmse_pooled"] = float(np.sqrt(squares.mean())) if len(ok) else math.nan
        for metric in AGGREGATED_METRICS:
            if metric not in ok:
                continue
            row[metric], row[f"{metric}_low"], row[f"{metric}_high"] = mean_interval(
                ok[metric].astype(float), confidence
            )
        rows.append(row)
    return pd.DataFrame(rows)
