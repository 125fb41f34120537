"""The results directory of a sweep: one file per trial, written atomically, and tables built from them.

Layout of ``DIR`` (every file is written to a temporary file in the same
folder and moved into place with ``os.replace``, so a reader or a killed
sweep never sees half a file)::

    DIR/sweep.json                                 sweep configuration (see below)
    DIR/recordings/<scenario>/run-<i>.npz          one recording per scenario and run,
                                                   shared byte for byte by every estimator
    DIR/trials/<scenario>/<label>/run-<i>.npz      one trial: per-step arrays + JSON "meta"
    DIR/bounds/<scenario>.npz                      the Cramer-Rao bound (times, covariance, runs)
    DIR/summary.csv                                one row per trial, regenerated from the trial files

``<label>`` is the estimator label (``pf[particle_count=2000]``) with characters
that are not portable in file names (``/ \\ : * ? " < > |``) replaced by
``_``; the exact label is inside each file.

``sweep.json`` holds ``root_seed``, ``runs``, ``scenarios`` (name -> the
scenario's tables, :meth:`~filter_zoo.comparisons.scenarios.Scenario.to_dict`),
``estimators`` (label -> ``{"name", "params", "label"}``), ``spawn_keys``
(how each stream's ``numpy.random.SeedSequence`` spawn key is formed),
``command`` (the command line) and ``versions`` (Python and package versions).

A trial file's arrays are those of :class:`~filter_zoo.comparisons.trials.TrialResult`
(``times``, ``true_poses``, ``means``, ``covs``, ``predict_wall``,
``predict_cpu``, ``update_wall``, ``update_cpu``, ``snapshot_steps``,
``snapshot_poses``, ``snapshot_weights``, and ``diagnostics/<key>`` for each
diagnostic); ``meta`` is a JSON string with ``scenario``, ``label``, ``run``,
``status`` (``"ok"`` or ``"failed"``), ``error`` (the traceback of a failed
trial), ``kidnap_step``, ``info`` (estimator name, parameters, spawn keys) and
``metrics`` (:class:`~filter_zoo.comparisons.metrics.TrialMetrics`).

The summary is CSV rather than Parquet: every tool reads it, and it needs no
pyarrow. Its columns: ``scenario``, ``estimator`` (the label),
``estimator_name``, ``run``, ``status``, ``error`` (last line of the
traceback), every :class:`~filter_zoo.comparisons.metrics.TrialMetrics` field,
``bound_position_rms``, ``rmse_to_bound`` (position RMSE over the
scenario's bound, over the steps ``ratio_basis`` names: ``"whole run"``, or
``"converged part"`` where the prior is uniform or the robot is kidnapped,
see :mod:`filter_zoo.comparisons.metrics`), ``ratio_rmse`` and
``ratio_bound_rms`` (the two terms of that ratio), ``truncation_share``
(share of steps the truncation changed the belief, Gaussian filters), and
for each diagnostic ``<key>`` (final value: totals for counters) and ``<key>_mean`` (mean over the run, e.g. particle count).

Public API used by the report generator (kept stable):

* ``ResultsStore(path)``
* ``.config() -> dict`` (empty if no sweep ran here)
* ``.summary() -> pandas.DataFrame``: one row per trial, read from the trial files
* ``.aggregate() -> pandas.DataFrame``: per scenario x estimator, see
  :func:`filter_zoo.comparisons.metrics.aggregate`, plus ``bound_position_rms`` and
  ``pooled_rmse_to_bound`` (pooled RMSE over the bound: the headline ratio) and ``ratio_basis``
* ``.trial(scenario, label, run) -> TrialResult``
* ``.recording(scenario, run) -> Recording``
* ``.bound(scenario) -> Bound``
* ``.scenarios()``, ``.labels(scenario)``, ``.runs(scenario, label)``: what is stored
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd

from filter_zoo.comparisons.bound import Bound
from filter_zoo.comparisons.metrics import aggregate as aggregate_summary
from filter_zoo.comparisons.metrics import bound_ratio_terms, diagnostic_shares, ratio_basis
from filter_zoo.comparisons.trials import TrialResult
from filter_zoo.world.files import atomic_write
from filter_zoo.world.recording import Recording

_UNSAFE = re.compile(r'[/\\:*?"<>|\x00-\x1f]')
_ARRAYS = (
    "times",
    "true_poses",
    "means",
    "covs",
    "predict_wall",
    "predict_cpu",
    "update_wall",
    "update_cpu",
    "snapshot_steps",
    "snapshot_poses",
    "snapshot_weights",
)
_DIAGNOSTIC_PREFIX = "diagnostics/"


def safe_name(label: str) -> str:
    """``label`` with characters that are not portable in file names replaced by ``_``."""
    return _UNSAFE.sub("_", label)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, set)):
        return list(value)
    return repr(value)


def dumps(data: Any) -> str:
    """JSON text; numpy scalars and arrays become plain numbers and lists, inf/NaN are kept."""
    return json.dumps(data, default=_json_default, sort_keys=True)


class ResultsStore:
    """A results directory (see the module docstring for layout and API).

    Parameters
    ----------
    path : str or os.PathLike
        The directory; created on first write.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"ResultsStore({str(self.path)!r})"

    # ------------------------------------------------------------ paths
    def recording_path(self, scenario: str, run: int) -> Path:
        return self.path / "recordings" / safe_name(scenario) / f"run-{int(run)}.npz"

    def trial_path(self, scenario: str, label: str, run: int) -> Path:
        return self.path / "trials" / safe_name(scenario) / safe_name(label) / f"run-{int(run)}.npz"

    def bound_path(self, scenario: str) -> Path:
        return self.path / "bounds" / f"{safe_name(scenario)}.npz"

    @property
    def summary_path(self) -> Path:
        return self.path / "summary.csv"

    @property
    def config_path(self) -> Path:
        return self.path / "sweep.json"

    # ------------------------------------------------------------ sweep configuration
    def config(self) -> dict[str, Any]:
        """The sweep configuration (``{}`` if none was written)."""
        if not self.config_path.exists():
            return {}
        return json.loads(self.config_path.read_text())

    def write_config(self, config: dict[str, Any]) -> None:
        """Replace ``sweep.json`` atomically."""
        atomic_write(
            self.config_path, lambda stream: stream.write(json.dumps(config, indent=2, default=_json_default).encode())
        )

    def check_writable(self) -> None:
        """Raise ``ValueError`` naming the directory unless files can be created in it."""
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=self.path, prefix=".write-test-"):
                pass
        except OSError as error:
            raise ValueError(
                f"output directory {str(self.path)!r} is not writable: {error.strerror or error}"
            ) from None

    # ------------------------------------------------------------ recordings
    def has_recording(self, scenario: str, run: int) -> bool:
        return self.recording_path(scenario, run).exists()

    def save_recording(self, scenario: str, run: int, recording: Recording) -> Path:
        """Write a recording once (``Recording.save`` is atomic)."""
        return recording.save(self.recording_path(scenario, run))

    def recording(self, scenario: str, run: int) -> Recording:
        """The recording every estimator of ``scenario`` saw in run ``run``."""
        path = self.recording_path(scenario, run)
        if not path.exists():
            raise ValueError(f"no recording for scenario {scenario!r} run {run} in {str(self.path)!r}")
        return Recording.load(path)

    # ------------------------------------------------------------ trials
    def has_trial(self, scenario: str, label: str, run: int) -> bool:
        return self.trial_path(scenario, label, run).exists()

    def save_trial(self, result: TrialResult) -> Path:
        """Write one trial's arrays and metadata (metrics included) atomically."""
        metrics = result.metrics()
        meta = {
            "scenario": result.scenario,
            "label": result.label,
            "run": result.run,
            "status": result.status,
            "error": result.error,
            "kidnap_step": result.kidnap_step,
            "info": result.info,
            "metrics": None if metrics is None else {**metrics.as_dict(), **diagnostic_shares(result.diagnostics)},
            "diagnostics": {
                key: {"final": _last_finite(values), "mean": _nanmean(values)}
                for key, values in result.diagnostics.items()
            },
        }
        arrays = {name: getattr(result, name) for name in _ARRAYS}
        arrays.update({_DIAGNOSTIC_PREFIX + key: values for key, values in result.diagnostics.items()})

        def write(stream: IO[bytes]) -> None:
            np.savez(stream, meta=np.array(dumps(meta)), **arrays)

        return atomic_write(self.trial_path(result.scenario, result.label, result.run), write)

    def trial_meta(self, scenario: str, label: str, run: int) -> dict[str, Any]:
        """The JSON metadata of one trial (cheap: no per-step arrays are read)."""
        return self._read_meta(self.trial_path(scenario, label, run))

    @staticmethod
    def _read_meta(path: Path) -> dict[str, Any]:
        with np.load(path, allow_pickle=False) as data:
            return json.loads(str(data["meta"]))

    def trial(self, scenario: str, label: str, run: int) -> TrialResult:
        """One stored trial with its per-step arrays."""
        path = self.trial_path(scenario, label, run)
        if not path.exists():
            raise ValueError(
                f"no trial for scenario {scenario!r}, estimator {label!r}, run {run} in {str(self.path)!r}"
            )
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {name: data[name] for name in _ARRAYS}
            diagnostics = {
                key[len(_DIAGNOSTIC_PREFIX) :]: data[key] for key in data.files if key.startswith(_DIAGNOSTIC_PREFIX)
            }
        return TrialResult(
            scenario=meta["scenario"],
            label=meta["label"],
            run=meta["run"],
            status=meta["status"],
            error=meta["error"],
            kidnap_step=meta["kidnap_step"],
            info=meta["info"],
            diagnostics=diagnostics,
            **arrays,
        )

    def _trial_files(self) -> Iterator[Path]:
        root = self.path / "trials"
        if root.exists():
            yield from sorted(root.glob("*/*/run-*.npz"))

    def finished(self) -> set[tuple[str, str, int]]:
        """``(scenario, label, run)`` of every stored trial, ok or failed."""
        out = set()
        for path in self._trial_files():
            meta = self._read_meta(path)
            out.add((meta["scenario"], meta["label"], int(meta["run"])))
        return out

    def scenarios(self) -> list[str]:
        """Scenario names with stored trials."""
        return sorted({scenario for scenario, _, _ in self.finished()})

    def labels(self, scenario: str) -> list[str]:
        """Estimator labels with stored trials in ``scenario``."""
        return sorted({label for s, label, _ in self.finished() if s == scenario})

    def runs(self, scenario: str, label: str) -> list[int]:
        """Run indices stored for one scenario and estimator."""
        return sorted(run for s, l, run in self.finished() if s == scenario and l == label)

    # ------------------------------------------------------------ bounds
    def save_bound(self, scenario: str, bound: Bound) -> Path:
        def write(stream: IO[bytes]) -> None:
            np.savez(stream, times=bound.times, covariance=bound.covariance, runs=np.array(bound.runs))

        return atomic_write(self.bound_path(scenario), write)

    def has_bound(self, scenario: str) -> bool:
        return self.bound_path(scenario).exists()

    def bound(self, scenario: str) -> Bound:
        """The Cramer-Rao bound of ``scenario`` over its stored recordings."""
        path = self.bound_path(scenario)
        if not path.exists():
            raise ValueError(f"no bound for scenario {scenario!r} in {str(self.path)!r}")
        with np.load(path, allow_pickle=False) as data:
            return Bound(times=data["times"], covariance=data["covariance"], runs=int(data["runs"]))

    # ------------------------------------------------------------ tables
    def summary(self) -> pd.DataFrame:
        """One row per stored trial, built from the trial files (columns in the module docstring)."""
        rows = []
        bounds: dict[str, Bound | None] = {}
        scenario_tables = self.config().get("scenarios", {})
        for path in self._trial_files():
            meta = self._read_meta(path)
            scenario = meta["scenario"]
            if scenario not in bounds:
                bounds[scenario] = self.bound(scenario) if self.has_bound(scenario) else None
            row: dict[str, Any] = {
                "scenario": scenario,
                "estimator": meta["label"],
                "estimator_name": meta["info"].get("estimator", meta["label"]),
                "run": int(meta["run"]),
                "status": meta["status"],
                "error": meta["error"].strip().splitlines()[-1] if meta["error"].strip() else "",
            }
            row.update(meta["metrics"] or {})
            bound = bounds[scenario]
            row["bound_position_rms"] = bound.position_rms if bound is not None else math.nan
            row["ratio_basis"] = ratio_basis(scenario_tables.get(scenario, {}))
            row["ratio_rmse"], row["ratio_bound_rms"] = (
                bound_ratio_terms(row, row["ratio_basis"], bound.times, bound.position)
                if bound is not None
                else (math.nan, math.nan)
            )
            row["rmse_to_bound"] = (
                row["ratio_rmse"] / row["ratio_bound_rms"] if row["ratio_bound_rms"] > 0 else math.nan
            )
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

    def write_summary(self) -> Path:
        """Regenerate ``summary.csv`` from the trial files (atomically)."""
        frame = self.summary()
        return atomic_write(self.summary_path, lambda stream: stream.write(frame.to_csv(index=False).encode()))

    def aggregate(self, confidence: float = 0.95) -> pd.DataFrame:
        """Per scenario x estimator table (:func:`filter_zoo.comparisons.metrics.aggregate`) with the bound's RMS."""
        summary = self.summary()
        if summary.empty:
            return pd.DataFrame(columns=["scenario", "estimator", "runs"])
        if "lost" not in summary:
            summary["lost"] = pd.array([pd.NA] * len(summary), dtype="boolean")
        table = aggregate_summary(summary, confidence)
        bounds = summary.groupby("scenario")["bound_position_rms"].first()
        table["bound_position_rms"] = table["scenario"].map(bounds)
        table["ratio_basis"] = table["scenario"].map(summary.groupby("scenario")["ratio_basis"].first())
        return table


def _last_finite(values: np.ndarray) -> float:
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(finite[-1]) if finite.size else math.nan


def _nanmean(values: np.ndarray) -> float:
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(finite.mean()) if finite.size else math.nan
