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
    DIR/quarantine/<same relative path>            unreadable files moved aside by a resumed sweep
    DIR/.lock                                      the write lock: holder's pid and host

Healing. Every file is read through a size cap on its ``.npy`` headers and
checked (a trial file's metadata must match its own path, so a file copied
under another name is not counted twice). Readers (:meth:`ResultsStore.summary`
and the listings) skip a file they cannot use and remember it,
:meth:`ResultsStore.skipped_files`; a resumed sweep moves such files to
``quarantine/`` (:meth:`ResultsStore.quarantine_damaged`) and redoes them. A
damaged ``sweep.json`` is an error naming it and how to recover.

Locking. :meth:`ResultsStore.lock` holds an advisory ``flock`` on ``DIR/.lock``
while a sweep writes; a second sweep on the same directory is refused with
one line naming the holder, and a lock whose holder died is taken over (the
kernel drops a dead process's ``flock``).

``<label>`` is the estimator label (``pf[particle_count=2000]``) with characters
that are not portable in file names (``/ \\ : * ? " < > |``) replaced by
``_``; the exact label is inside each file.

``sweep.json`` holds ``root_seed``, ``runs``, ``scenarios`` (name -> the
scenario's tables, :meth:`~filter_zoo.comparisons.scenarios.Scenario.to_dict`),
``estimators`` (label -> ``{"name", "params", "label", "spec", "tags"}``, ``spec``
being :attr:`~filter_zoo.comparisons.trials.EstimatorConfig.spec`, the canonical spelling), ``spawn_keys``
(how each stream's ``numpy.random.SeedSequence`` spawn key is formed),
``command`` (the command line) and ``versions`` (Python and package versions).

A trial file's arrays are those of :class:`~filter_zoo.comparisons.trials.TrialResult`
(``times``, ``true_poses``, ``means``, ``covs``, ``predict_wall``,
``predict_cpu``, ``update_wall``, ``update_cpu``, ``snapshot_steps``,
``snapshot_poses``, ``snapshot_weights``, and ``diagnostics/<key>`` for each
diagnostic); ``meta`` is a JSON string with ``scenario``, ``label``, ``run``,
``status`` (``"ok"`` or ``"failed"``), ``error`` (the traceback of a failed
trial), ``kidnap_step``, ``info`` (estimator name, parameters, canonical
``spec``, ``class`` as ``module:QualName``, ``tags`` (the estimator's tags as a dict), spawn keys; enough to label
results without importing the estimator) and
``metrics`` (:class:`~filter_zoo.comparisons.metrics.TrialMetrics`).

The summary is CSV rather than Parquet: every tool reads it, and it needs no
pyarrow. Its columns: ``scenario``, ``estimator`` (the label),
``estimator_name``, ``estimator_spec`` (the canonical spec), ``estimator_family`` (the ``family`` tag stored
at sweep time: ``particle``, ``gaussian`` or ``other``), ``run``, ``status``, ``error`` (last line of the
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
* ``.skipped_files() -> list[str]``: one line per unreadable file the calls above left out
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import re
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd

from filter_zoo.comparisons.bound import Bound
from filter_zoo.comparisons.metrics import aggregate as aggregate_summary
from filter_zoo.comparisons.metrics import bound_ratio_terms, diagnostic_shares, ratio_basis, truth_free_scores
from filter_zoo.comparisons.trials import TrialResult
from filter_zoo.estimators.tags import FAMILIES as ESTIMATOR_FAMILIES
from filter_zoo.world.files import NPZ_ERRORS, atomic_write, describe_error, open_npz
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
#: The write lock of a results directory (see :meth:`ResultsStore.lock`).
LOCK_NAME = ".lock"


def safe_name(label: str) -> str:
    """``label`` with characters that are not portable in file names replaced by ``_`` (and ``.``/``..`` made safe)."""
    name = _UNSAFE.sub("_", label)
    # "." and ".." would name the parent folders themselves, writing outside the store's layout.
    return name.replace(".", "_") if name in ("", ".", "..") else name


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
        self._skipped: dict[Path, str] = {}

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
        """The sweep configuration (``{}`` if none was written).

        Raises
        ------
        ValueError
            ``sweep.json`` is not valid UTF-8 JSON, or lacks the fields and types
            a sweep writes; the message names the file and how to recover.
        """
        if not self.config_path.exists():
            return {}
        try:
            config = json.loads(self.config_path.read_bytes().decode("utf-8"))
            problem = _config_problem(config)
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
            problem = describe_error(error)
        if problem:
            raise ValueError(
                f"{str(self.config_path)!r} is damaged ({problem}); restore it from a copy, or move it aside and "
                "re-run the sweep's command (kept in the trial files' metadata) to write a new one"
            )
        return config

    def write_config(self, config: dict[str, Any]) -> None:
        """Replace ``sweep.json`` atomically."""
        atomic_write(
            self.config_path, lambda stream: stream.write(json.dumps(config, indent=2, default=_json_default).encode())
        )

    @property
    def lock_path(self) -> Path:
        return self.path / LOCK_NAME

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the directory's write lock for the ``with`` block: one writing process at a time.

        The lock is ``fcntl.flock`` on ``DIR/.lock``, a file holding the
        holder's pid and host. The kernel releases it when its holder dies,
        however it dies, so a lock left by a dead process is simply taken
        over (its file is then rewritten with this process's pid and host).

        Raises
        ------
        ValueError
            Another live process holds the lock; the message names it.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        handle = open(self.lock_path, "a+b")  # noqa: SIM115 - held for the whole with-block
        try:
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.seek(0)
                holder = handle.read(200).decode("utf-8", "replace").strip() or "an unknown process"
                raise ValueError(
                    f"{str(self.path)!r} is being written by another sweep ({holder}); "
                    "wait for it to finish or use another output directory"
                ) from None
            handle.seek(0)
            handle.truncate()
            handle.write(f"pid {os.getpid()} on host {socket.gethostname()}\n".encode())
            handle.flush()
            yield
        finally:
            handle.close()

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
            "metrics": None
            if metrics is None
            else {
                **metrics.as_dict(),
                **diagnostic_shares(result.diagnostics),
                **truth_free_scores(result.diagnostics),
            },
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

    def _read_meta(self, path: Path) -> dict[str, Any]:
        """A trial file's metadata, checked against the file's own name.

        Raises
        ------
        ValueError
            Naming the file: unreadable, metadata missing or malformed, or
            metadata for another trial than its path says (a copied file).
        """
        try:
            with open_npz(path) as data:
                meta = json.loads(str(data["meta"]))
            scenario, label, run = meta["scenario"], meta["label"], meta["run"]
            if not (isinstance(scenario, str) and isinstance(label, str) and isinstance(run, int)):
                raise ValueError("scenario, label and run must be text, text and an integer")
            for key in ("status", "error", "info", "metrics", "diagnostics", "kidnap_step"):
                meta[key]  # noqa: B018 - every reader needs these keys; a missing one is a damaged file
        except NPZ_ERRORS as error:
            raise ValueError(f"trial file {str(path)!r} is unreadable: {describe_error(error)}") from None
        if self.trial_path(scenario, label, run) != path:
            raise ValueError(
                f"trial file {str(path)!r} holds scenario {scenario!r}, estimator {label!r}, run {run}, "
                "not what its name says (copied or renamed)"
            )
        return meta

    def trial(self, scenario: str, label: str, run: int) -> TrialResult:
        """One stored trial with its per-step arrays."""
        path = self.trial_path(scenario, label, run)
        if not path.exists():
            raise ValueError(
                f"no trial for scenario {scenario!r}, estimator {label!r}, run {run} in {str(self.path)!r}"
            )
        meta = self._read_meta(path)
        try:
            with open_npz(path) as data:
                arrays = {name: data[name] for name in _ARRAYS}
                diagnostics = {
                    key[len(_DIAGNOSTIC_PREFIX) :]: data[key]
                    for key in data.files
                    if key.startswith(_DIAGNOSTIC_PREFIX)
                }
        except NPZ_ERRORS as error:
            raise ValueError(f"trial file {str(path)!r} is unreadable: {describe_error(error)}") from None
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

    def _readable_trials(self) -> Iterator[tuple[Path, dict[str, Any]]]:
        """``(path, meta)`` of every readable trial file; the others go to :meth:`skipped_files`."""
        for path in self._trial_files():
            try:
                yield path, self._read_meta(path)
            except ValueError as error:
                self._skipped.setdefault(path, str(error))

    def finished(self) -> set[tuple[str, str, int]]:
        """``(scenario, label, run)`` of every readable stored trial, ok or failed (see :meth:`skipped_files`)."""
        return {(meta["scenario"], meta["label"], int(meta["run"])) for _, meta in self._readable_trials()}

    def skipped_files(self) -> list[str]:
        """One line per unreadable file this store has skipped so far, naming it and why.

        :meth:`finished`, :meth:`summary`, :meth:`aggregate` and the listing
        methods leave damaged trial files out instead of failing; a report
        should print these lines so the reader knows what is missing. A
        sweep resumed on the directory moves such files to ``quarantine/``
        (:meth:`quarantine_damaged`) and redoes them.
        """
        return [f"skipped {message}" for message in self._skipped.values()]

    def quarantine(self, path: Path) -> Path:
        """Move ``path`` (inside this store) to ``quarantine/`` under the same relative path; returns where."""
        relative = Path(path).relative_to(self.path)
        target = self.path / "quarantine" / relative
        suffix = 0
        while target.exists():
            suffix += 1
            target = self.path / "quarantine" / relative.with_name(f"{relative.name}.{suffix}")
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(path, target)
        return target

    def quarantine_damaged(self) -> list[str]:
        """Move every unreadable trial or recording file to ``quarantine/``, so a sweep redoes it.

        Returns
        -------
        list of str
            One line per file moved: its path, why, and where it went.
        """
        damaged: dict[Path, str] = {}
        for path in self._trial_files():
            try:
                self._read_meta(path)
            except ValueError as error:
                damaged[path] = str(error)
        root = self.path / "recordings"
        for path in sorted(root.glob("*/run-*.npz")) if root.exists() else ():
            try:
                Recording.load(path)
            except ValueError as error:
                damaged[path] = str(error)
        moved = []
        for path, reason in damaged.items():
            target = self.quarantine(path)
            self._skipped.pop(path, None)
            moved.append(f"{reason}; moved to {str(target)!r} and will be redone")
        return moved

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
        try:
            with open_npz(path) as data:
                return Bound(times=data["times"], covariance=data["covariance"], runs=int(data["runs"]))
        except NPZ_ERRORS as error:
            raise ValueError(f"bound file {str(path)!r} is unreadable: {describe_error(error)}") from None

    def remove_bound(self, scenario: str) -> None:
        """Delete a scenario's bound (one that could not be computed must not be left stale)."""
        self.bound_path(scenario).unlink(missing_ok=True)

    def _bound_or_none(self, scenario: str) -> Bound | None:
        if not self.has_bound(scenario):
            return None
        try:
            return self.bound(scenario)
        except ValueError as error:
            self._skipped.setdefault(self.bound_path(scenario), str(error))
            return None

    # ------------------------------------------------------------ tables
    def summary(self) -> pd.DataFrame:
        """One row per stored trial, built from the trial files (columns in the module docstring)."""
        rows = []
        bounds: dict[str, Bound | None] = {}
        config = self.config()
        scenario_tables = config.get("scenarios", {})
        estimator_records = config.get("estimators", {})
        for _, meta in self._readable_trials():
            scenario = meta["scenario"]
            if scenario not in bounds:
                bounds[scenario] = self._bound_or_none(scenario)
            row: dict[str, Any] = {
                "scenario": scenario,
                "estimator": meta["label"],
                "estimator_name": meta["info"].get("estimator", meta["label"]),
                "estimator_spec": meta["info"].get("spec", meta["label"]),
                "estimator_family": _stored_family(meta["info"], estimator_records.get(meta["label"], {})),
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


def _stored_family(info: dict[str, Any], record: dict[str, Any]) -> str:
    """The estimator family stored with a trial (its ``info["tags"]``, else ``sweep.json``'s), or ``"other"``."""
    for tags in (info.get("tags"), record.get("tags")):
        if isinstance(tags, dict) and tags.get("family") in ESTIMATOR_FAMILIES:
            return str(tags["family"])
    return "other"


def _config_problem(config: Any) -> str:
    """What is wrong with a parsed ``sweep.json`` ("" if nothing)."""
    if not isinstance(config, dict):
        return f"not a JSON object but {type(config).__name__}"
    seed = config.get("root_seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        return f"root_seed must be an integer >= 0, got {seed!r}"
    runs = config.get("runs")
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 0:
        return f"runs must be an integer >= 0, got {runs!r}"
    for key in ("scenarios", "estimators"):
        tables = config.get(key)
        if not isinstance(tables, dict) or not all(isinstance(value, dict) for value in tables.values()):
            return f"{key} must map names to tables, got {type(tables).__name__}"
    return ""


def _last_finite(values: np.ndarray) -> float:
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(finite[-1]) if finite.size else math.nan


def _nanmean(values: np.ndarray) -> float:
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(finite.mean()) if finite.size else math.nan
