"""The stored results a report is built from: one results directory, its tables and trials, loaded once."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from filter_zoo.comparisons.store.tables import MAX_DRAWN_RUNS, drawn_runs

__all__ = ["MAX_DRAWN_RUNS", "ReportData", "drawn_runs"]


def _per_step_quantities() -> dict[str, tuple[tuple[str, ...], Any]]:
    """Per-step quantity -> (the stored arrays it needs, how it is computed from them)."""
    from filter_zoo.comparisons.measures.metrics import heading_errors, nees, position_errors

    return {
        "position_errors": (("true_poses", "means"), lambda a: position_errors(a["true_poses"], a["means"])),
        "heading_errors": (("true_poses", "means"), lambda a: heading_errors(a["true_poses"], a["means"])),
        "nees": (("true_poses", "means", "covs"), lambda a: nees(a["true_poses"], a["means"], a["covs"])),
    }


class ReportData:
    """Everything the sections read from one results directory, loaded once.

    Sections get one of these (see :mod:`filter_zoo.reports.sections`): the
    store and its tables, the output directory and figure writer, the palette,
    and notes to show at the top of the page. Nothing here runs or simulates.

    Parameters
    ----------
    store : comparisons.store.ResultsStore
    out : pathlib.Path
        Output directory of the report.
    writer : reports.figures.FigureWriter
    """

    def __init__(self, store: Any, out: Path, writer: Any, *, allow_plugins: bool = False) -> None:
        from filter_zoo.comparisons.store.catalogue import catalogue
        from filter_zoo.reports.figures import Palette

        self.store = store
        self.allow_plugins = bool(allow_plugins)
        self.out = Path(out)
        self.writer = writer
        self.config = store.config()
        self.summary = store.summary()
        self.aggregate = store.aggregate(summary=self.summary)
        if self.summary.empty:
            raise ValueError(f"results directory {str(store.path)!r} holds no trials")
        self.root_seed = self.config.get("root_seed", "n/a")
        configured = list(self.config.get("estimators", {}))
        stored = list(dict.fromkeys(self.summary["estimator"]))
        self.labels = [label for label in configured if label in stored] + [l for l in stored if l not in configured]
        self.params = {label: entry.get("params", {}) for label, entry in self.config.get("estimators", {}).items()}
        self.names = {label: entry.get("name", label) for label, entry in self.config.get("estimators", {}).items()}
        configured_scenarios = list(self.config.get("scenarios", {}))
        stored_scenarios = list(dict.fromkeys(self.summary["scenario"]))
        self.scenarios = [name for name in configured_scenarios if name in stored_scenarios] + [
            name for name in stored_scenarios if name not in configured_scenarios
        ]
        self.palette = Palette(self.labels)
        #: What each estimator is (family tag, parameters), from the stored results: nothing is imported.
        self.stored = catalogue(self.config, self.summary)
        self.notes: list[str] = []
        #: Unreadable files the store skipped (one line each), shown on the page and printed on stderr.
        self.skipped = list(store.skipped_files())
        failed = self.summary[self.summary["status"] != "ok"]
        if len(failed):
            self.notes.append(
                f"{len(failed)} trial(s) failed and are excluded from the statistics: "
                + "; ".join(
                    f"{row.scenario}/{row.estimator}/run {row.run}: {row.error}" for row in failed.head(5).itertuples()
                )
            )
        self._trials: dict[tuple[str, str, int], Any] = {}
        #: One line per exercise left out of the page (set when :attr:`exercises` is read).
        self.exercises_skipped: list[str] = []

    @classmethod
    def open(cls, results: str | Path, out: str | Path, writer: Any, *, allow_plugins: bool = False) -> ReportData:
        """Load the store at ``results`` (``ValueError`` if it is not a results directory).

        ``allow_plugins`` lets figures that re-run an estimator (the animation) import a plug-in
        (``module:Class``) named in the results; without it nothing named there is imported.
        """
        from filter_zoo.comparisons.store import ResultsStore

        path = Path(results)
        if not (path / "trials").is_dir():
            raise ValueError(f"{str(path)!r} is not a results directory (no trials/ folder)")
        return cls(ResultsStore(path), Path(out), writer, allow_plugins=allow_plugins)

    def skip(self, line: str) -> None:
        """Record a damaged file a section left out (one line naming it); the page and stderr list them all."""
        if line not in self.skipped:
            self.skipped.append(line)

    def skipped_note(self) -> str | None:
        """The page's note on every damaged file skipped while building it (``None`` if there was none)."""
        if not self.skipped:
            return None
        return f"{len(self.skipped)} damaged file(s) were skipped and what they hold is left out: " + "; ".join(
            self.skipped
        )

    # ------------------------------------------------------------ data access
    def recording(self, scenario: str, run: int) -> Any:
        """The stored recording of ``scenario``'s run ``run``, or ``None`` (and a skipped line) if it is damaged."""
        try:
            return self.store.recording(scenario, run)
        except ValueError as error:
            self.skip(f"skipped {error}")
            return None

    def trial(self, scenario: str, label: str, run: int) -> Any:
        """Trial ``run`` of ``label`` on ``scenario``, read once and then kept."""
        key = (scenario, label, int(run))
        if key not in self._trials:
            self._trials[key] = self.store.trial(scenario, label, int(run))
        return self._trials[key]

    def has_truth(self, scenario: str) -> bool:
        """Whether ``scenario``'s trials were scored against ground truth (a log without it has "lost" NA)."""
        rows = self.summary[(self.summary["scenario"] == scenario) & (self.summary["status"] == "ok")]
        return bool(len(rows)) and bool(rows["lost"].notna().any())

    def ok_runs(self, scenario: str, label: str) -> list[int]:
        """The runs of ``label`` on ``scenario`` that finished, in order."""
        rows = self.summary[
            (self.summary["scenario"] == scenario)
            & (self.summary["estimator"] == label)
            & (self.summary["status"] == "ok")
        ]
        return sorted(int(run) for run in rows["run"])

    def ok_trials(self, scenario: str, label: str) -> list[Any]:
        """The successful trials of ``label`` in ``scenario``, in run order (read each time, not kept)."""
        return [self.store.trial(scenario, label, run) for run in self.ok_runs(scenario, label)]

    def kidnap_step(self, scenario: str, label: str) -> int:
        """The kidnap step of ``label``'s first successful trial in ``scenario`` (-1: none), from its metadata."""
        runs = self.ok_runs(scenario, label)
        return int(self.store.trial_meta(scenario, label, runs[0])["kidnap_step"]) if runs else -1

    def per_step(self, scenario: str, labels: list[str], attribute: str) -> tuple[Any, dict[str, np.ndarray]]:
        """The time grid and, per label with successful trials, ``attribute`` of each drawn run, stacked (runs, K+1).

        ``attribute`` is a stored array (``means``, ``covs``, ...) or a quantity computed from them
        (``position_errors``, ``heading_errors``, ``nees``); only the arrays it needs are read, of the runs
        :func:`drawn_runs` picks. ``(None, {})`` when no label has a successful trial in ``scenario``.
        """
        needs, compute = _per_step_quantities().get(attribute, ((attribute,), lambda a: a[attribute]))
        times, values = None, {}
        for label in labels:
            rows = []
            for run in drawn_runs(self.ok_runs(scenario, label)):
                arrays = self.store.per_step(scenario, label, run, ("times", *needs))
                times = arrays["times"] if times is None else times
                rows.append(compute(arrays))
            if rows:
                values[label] = np.stack(rows)
        return times, values

    def aggregate_rows(self, scenario: str) -> list[tuple[str, pd.Series]]:
        """``(label, aggregate row)`` of every estimator with one in ``scenario``, in display order."""
        rows = ((label, self.aggregate_row(scenario, label)) for label in self.scenario_labels(scenario))
        return [(label, row) for label, row in rows if row is not None]

    def scenario_labels(self, scenario: str) -> list[str]:
        """The estimator labels with results on ``scenario``, in the page's order."""
        present = set(self.summary.loc[self.summary["scenario"] == scenario, "estimator"])
        return [label for label in self.labels if label in present]

    def aggregate_row(self, scenario: str, label: str) -> pd.Series | None:
        """The aggregate table's row of ``label`` on ``scenario``, or None."""
        rows = self.aggregate[(self.aggregate["scenario"] == scenario) & (self.aggregate["estimator"] == label)]
        return None if rows.empty else rows.iloc[0]

    def is_particle(self, label: str) -> bool:
        """Whether ``label`` is a particle filter, by its stored ``family`` tag."""
        entry = self.stored.get(label)
        return entry is not None and entry.family == "particle"

    def draws_cloud(self, label: str) -> bool:
        """Whether ``label``'s belief is drawn as a weighted cloud.

        Particles, a Gaussian sum's component means or a grid's cells
        (:attr:`~filter_zoo.comparisons.store.catalogue.StoredEstimator.multimodal`, from its stored tags).
        """
        entry = self.stored.get(label)
        return entry is not None and entry.multimodal

    def particle_count(self, label: str) -> int | None:
        """The particle count of a particle filter label (its parameter, else the mean count it reported)."""
        if not self.is_particle(label):
            return None
        params = self.stored[label].params
        for key in ("particle_count", "particles", "max_particles"):
            if key in params:
                return int(params[key])
        rows = self.summary[self.summary["estimator"] == label]
        if "particles_mean" in rows and rows["particles_mean"].notna().any():
            return int(round(float(rows["particles_mean"].mean())))
        return None

    def effective_params(self, scenario: str, label: str) -> dict[str, Any]:
        """Every parameter of ``label`` as it ran (defaults included), from its stored canonical spec."""
        entry = self.stored.get(label)
        return dict(entry.params) if entry is not None else dict(self.params.get(label, {}))

    def rebuild_estimator(self, scenario: str, label: str) -> Any:
        """A fresh estimator of ``label`` for ``scenario``, to re-run a stored trial.

        Raises
        ------
        ValueError
            The estimator is a plug-in (``module:Class``) and plug-ins are not allowed: importing a
            module named in a results directory would run its code.
        """
        from filter_zoo.comparisons.scenarios import scenario_from_dict
        from filter_zoo.comparisons.sweeps.trials import EstimatorConfig

        entry = self.config["estimators"][label]
        if ":" in entry["name"] and not self.allow_plugins:
            raise ValueError(f"{label!r} is a plug-in ({entry['name']}); pass --allow-plugins to import it")
        config = EstimatorConfig(entry["name"], entry.get("params", {}), entry.get("label", label))
        return config.build(scenario_from_dict(self.config["scenarios"][scenario]).model())

    def representative_run(self, scenario: str) -> int:
        """The run whose mean log position RMSE over estimators is the median one (ties: lowest run)."""
        rows = self.summary[(self.summary["scenario"] == scenario) & (self.summary["status"] == "ok")]
        if rows.empty:
            return 0
        score = np.log(rows["position_rmse"].astype(float).clip(lower=1e-12)).groupby(rows["run"]).mean().sort_values()
        return int(score.index[(len(score) - 1) // 2])

    def export_trials_csv(self) -> Path:
        """The per-trial table as ``OUT/trials.csv``."""
        path = self.out / "trials.csv"
        self.out.mkdir(parents=True, exist_ok=True)
        self.summary.to_csv(path, index=False)
        return path

    def bound(self, scenario: str) -> Any:
        """The stored Cramer-Rao bound of ``scenario`` (``None`` if there is none)."""
        try:
            return self.store.bound(scenario)
        except (OSError, KeyError, ValueError):
            return None

    def trajectory_labels(self, scenario: str) -> list[str]:
        """At most one label per family (the default configuration if present) so the figure stays readable."""
        from filter_zoo.reports.figures import family

        chosen: dict[str, str] = {}
        for label in self.scenario_labels(scenario):
            name = family(label)
            if name not in chosen or label == name:
                chosen[name] = label
        return list(chosen.values())

    @functools.cached_property
    def design(self) -> Any:
        """The report sweep's design record (:class:`~filter_zoo.comparisons.judging.report_sweep.Design`), or ``None``."""
        from filter_zoo.comparisons.judging.report_sweep import load_design

        return load_design(self.store.path)

    @functools.cached_property
    def findings(self) -> list[Any]:
        """The registered part (i) readings judged (:func:`filter_zoo.comparisons.judging.findings.findings`), once."""
        from filter_zoo.comparisons.judging.findings import findings

        return findings(self.summary, self.design)

    @functools.cached_property
    def exercises(self) -> Any:
        """Exercises 1-3 as stored beside the sweep (``None`` if they were not run into it); computes nothing.

        An exercise with a damaged or missing file is ``None``, and the file is
        named in :attr:`skipped` and in :attr:`exercises_skipped`.
        """
        from filter_zoo.comparisons.exercises import read_exercises

        stored, skipped = read_exercises(self.store.path)
        self.exercises_skipped = skipped
        for line in skipped:
            self.skip(line)
        return stored
