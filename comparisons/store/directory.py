""":class:`ResultsStore`: where each file of a results directory lives, which are readable, and the healing.

The layout, file formats and public API are described in
:mod:`filter_zoo.comparisons.store`; the files themselves are read and
written by :mod:`~filter_zoo.comparisons.store.files`, the lock is
:mod:`~filter_zoo.comparisons.store.locking`, the tables
:mod:`~filter_zoo.comparisons.store.tables`.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from filter_zoo.comparisons.measures.bound import Bound
from filter_zoo.comparisons.store.columns import is_grouped
from filter_zoo.comparisons.store.files import (
    config_problem,
    dumps,
    json_default,
    read_bound,
    read_recording_identity,
    read_trial,
    read_trial_arrays,
    read_trial_meta,
    recording_identity_problem,
    recording_seed,
    rewrite_trial,
    summary_record,
    trial_seed,
    write_bound,
    write_trial,
)
from filter_zoo.comparisons.store.frames import encode_frame, fingerprint
from filter_zoo.comparisons.store.index import TrialIndex, stat_key
from filter_zoo.comparisons.store.locking import check_writable, hold_lock
from filter_zoo.comparisons.store.names import file_name, legacy_name
from filter_zoo.comparisons.store.tables import aggregate_table, summary_table
from filter_zoo.comparisons.sweeps.trials import TrialResult
from filter_zoo.world.files import atomic_write, describe_error
from filter_zoo.world.recording import Recording

#: ``_read_meta``'s "the caller did not read sweep.json's seed" (``None`` is a seed record's "none").
_UNREAD: Any = object()


class ResultsStore:
    """A results directory (see :mod:`filter_zoo.comparisons.store` for layout and API).

    Parameters
    ----------
    path : str or os.PathLike
        The directory; created on first write.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._skipped: dict[Path, str] = {}
        self._seed_key: tuple[int, int] | None = None
        self._seed: Any = None
        self._index = TrialIndex(self.path)
        self._trials_root = os.fspath(self.path / "trials")

    def __repr__(self) -> str:
        return f"ResultsStore({str(self.path)!r})"

    # ------------------------------------------------------------ paths
    def recording_path(self, scenario: str, run: int) -> Path:
        """Where run ``run``'s recording of ``scenario`` is stored."""
        return self.path / "recordings" / file_name(scenario) / f"run-{int(run)}.npz"

    def trial_path(self, scenario: str, label: str, run: int) -> Path:
        """Where a trial is written: folders named by :func:`~filter_zoo.comparisons.store.names.file_name`."""
        return self.path / "trials" / file_name(scenario) / file_name(label) / f"run-{int(run)}.npz"

    def legacy_trial_path(self, scenario: str, label: str, run: int) -> Path:
        """Where earlier versions wrote a trial (:func:`~filter_zoo.comparisons.store.names.legacy_name`); still read."""
        return self.path / "trials" / legacy_name(scenario) / legacy_name(label) / f"run-{int(run)}.npz"

    def bound_path(self, scenario: str) -> Path:
        """Where the Cramer-Rao bound of ``scenario`` is stored."""
        return self.path / "bounds" / f"{file_name(scenario)}.npz"

    @property
    def summary_path(self) -> Path:
        """The per-trial table, ``DIR/summary.csv``."""
        return self.path / "summary.csv"

    @property
    def config_path(self) -> Path:
        """The sweep's record, ``DIR/sweep.json``."""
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
            problem = config_problem(config)
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
            problem = describe_error(error)
        if problem:
            raise ValueError(
                f"{str(self.config_path)!r} is damaged ({problem}); restore it from a copy, or move it aside and "
                "re-run the sweep's command (kept in the trial files' metadata) to write a new one"
            )
        return config

    def recorded_seed(self) -> Any:
        """``sweep.json``'s root seed (``None`` without one), read again only when the file changes."""
        try:
            stat = self.config_path.stat()
        except FileNotFoundError:
            return None
        key = (stat.st_mtime_ns, stat.st_size)
        if key != self._seed_key:
            self._seed, self._seed_key = self.config().get("root_seed"), key
        return self._seed

    def write_config(self, config: dict[str, Any]) -> None:
        """Replace ``sweep.json`` atomically."""
        atomic_write(
            self.config_path, lambda stream: stream.write(json.dumps(config, indent=2, default=json_default).encode())
        )

    def save_design(self, design: dict[str, Any]) -> None:
        """Store a report sweep's design record in ``sweep.json`` (under ``"design"``), under the write lock.

        The record describes how the sweep's run counts and costs were
        obtained; the next sweep into the directory writes a new ``sweep.json``
        without it, since it would no longer describe the runs.
        """
        with self.lock():
            config = self.config()
            if not config:
                raise ValueError(f"{str(self.config_path)!r} does not exist: run the sweep before storing its design")
            self.write_config({**config, "design": design})

    def lock(self) -> AbstractContextManager[None]:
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
        return hold_lock(self.path)

    def check_writable(self) -> None:
        """Raise ``ValueError`` naming the directory unless files can be created in it."""
        check_writable(self.path)

    # ------------------------------------------------------------ recordings
    def has_recording(self, scenario: str, run: int) -> bool:
        """Whether run ``run``'s recording of ``scenario`` is stored."""
        return self.recording_path(scenario, run).exists()

    def save_recording(self, scenario: str, run: int, recording: Recording) -> Path:
        """Write a recording once (``Recording.save`` is atomic)."""
        return recording.save(self.recording_path(scenario, run))

    def recording_runs(self, scenario: str) -> list[int]:
        """Run indices of the stored recordings of ``scenario``, ascending."""
        folder = self.recording_path(scenario, 0).parent
        runs = []
        for path in folder.glob("*.npz") if folder.is_dir() else ():
            stem = path.stem.rsplit("run", 1)[-1].lstrip("-_")
            if stem.isdigit() and self.recording_path(scenario, int(stem)) == path:
                runs.append(int(stem))
        return sorted(runs)

    def recording(self, scenario: str, run: int) -> Recording:
        """The recording every estimator of ``scenario`` saw in run ``run``.

        Raises
        ------
        ValueError
            Naming the file: missing, unreadable, or holding another run's or
            another seed's recording (copied or overwritten).
        """
        path = self.recording_path(scenario, run)
        if not path.exists():
            raise ValueError(f"no recording for scenario {scenario!r} run {run} in {str(self.path)!r}")
        recording = Recording.load(path)
        problem = recording_identity_problem(
            path, scenario, run, recording.extra.get("sweep"), recording.seed, self.recorded_seed()
        )
        if problem:
            raise ValueError(problem)
        return recording

    # ------------------------------------------------------------ trials
    def save_trial(self, result: TrialResult) -> Path:
        """Write one trial's arrays and metadata (metrics included) atomically."""
        return write_trial(self.trial_path(result.scenario, result.label, result.run), result)

    def trial_meta(self, scenario: str, label: str, run: int) -> dict[str, Any]:
        """The JSON metadata of one trial (cheap: no per-step arrays are read)."""
        return self._read_meta(self._stored_trial_path(scenario, label, run))

    def _stored_trial_path(self, scenario: str, label: str, run: int) -> Path:
        """The trial's file: its own name, or the legacy one if only that exists (a directory not yet migrated)."""
        path = self.trial_path(scenario, label, run)
        legacy = self.legacy_trial_path(scenario, label, run)
        return legacy if not path.exists() and legacy.exists() else path

    def _read_meta(self, path: Path, recorded: Any = _UNREAD) -> dict[str, Any]:
        """A trial file's metadata, checked against the file's own name.

        ``recorded``: :meth:`recorded_seed`, if the caller read it for many files.

        Raises
        ------
        ValueError
            Naming the file: unreadable, metadata missing or malformed, or
            metadata for another trial than its path says (a copied file).
        """
        key = stat_key(path)  # before reading: a file replaced meanwhile no longer matches its row
        meta = self._index.meta(path, key) if key is not None else None
        if meta is None:
            meta = read_trial_meta(path)
            if key is not None:
                self._index.put(path, key, meta, dumps(summary_record(meta)))
        scenario, label, run = meta["scenario"], meta["label"], meta["run"]
        # Compared as text (for 10^5 files, building two Paths each costs more than reading their metadata).
        text, root, sep = os.fspath(path), self._trials_root, os.sep
        if text != f"{root}{sep}{file_name(scenario)}{sep}{file_name(label)}{sep}run-{run}.npz" and (
            text != f"{root}{sep}{legacy_name(scenario)}{sep}{legacy_name(label)}{sep}run-{run}.npz"
        ):
            raise ValueError(
                f"trial file {str(path)!r} holds scenario {scenario!r}, estimator {label!r}, run {run}, "
                "not what its name says (copied or renamed)"
            )
        seed = trial_seed(meta)
        recorded = self.recorded_seed() if recorded is _UNREAD else recorded
        if seed is not None and isinstance(recorded, int) and seed != recorded:
            raise ValueError(
                f"trial file {str(path)!r} holds a trial of seed {seed}, but this sweep's seed is {recorded}"
            )
        return meta

    def trial(self, scenario: str, label: str, run: int) -> TrialResult:
        """One stored trial with its per-step arrays."""
        path = self._stored_trial_path(scenario, label, run)
        if not path.exists():
            raise ValueError(
                f"no trial for scenario {scenario!r}, estimator {label!r}, run {run} in {str(self.path)!r}"
            )
        return read_trial(path, self._read_meta(path))

    def _trial_files(self) -> Iterator[Path]:
        root = self.path / "trials"
        if root.exists():
            # Sorted as Paths sort (part by part), on their text: 10^5 Path comparisons are slow.
            yield from sorted(root.glob("*/*/run-*.npz"), key=lambda path: os.fspath(path).split(os.sep))

    def _readable_trials(self, files: list[Path] | None = None) -> Iterator[tuple[Path, dict[str, Any]]]:
        """``(path, meta)`` of every readable trial file (of ``files``, if given); the others go to :meth:`skipped_files`."""
        try:
            recorded = self.recorded_seed()
        except ValueError:
            recorded = _UNREAD  # a damaged sweep.json: each file's read says so, as without this shortcut
        for path in self._trial_files() if files is None else files:
            try:
                yield path, self._read_meta(path, recorded)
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

    def _recording_files(self) -> Iterator[tuple[Path, str, int]]:
        """``(path, scenario folder, run)`` of every recording file."""
        root = self.path / "recordings"
        for path in sorted(root.glob("*/run-*.npz")) if root.exists() else ():
            run = path.stem.removeprefix("run-")
            if run.isdigit():
                yield path, path.parent.name, int(run)

    def check_identity(self, root_seed: int) -> None:
        """Refuse to add to a directory whose files were made with another root seed.

        ``sweep.json`` records the seed, but it can be lost (its own damage
        message suggests moving it aside); the trial and recording files carry
        the seed too, and are checked here, reading only their metadata.

        Raises
        ------
        ValueError
            One line naming the first such file, its seed and this sweep's.
        """
        for path, meta in self._readable_trials():
            seed = trial_seed(meta)
            if seed is not None and seed != root_seed:
                raise ValueError(
                    f"{str(path)!r}: trial seed {seed} but this sweep's seed is {root_seed}; "
                    "use the same seed or another output directory"
                )
        for path, _, _ in self._recording_files():
            try:
                seed = recording_seed(*read_recording_identity(path))
            except ValueError:
                continue  # unreadable: quarantined and simulated again
            if seed is not None and seed != root_seed:
                raise ValueError(
                    f"{str(path)!r}: recording seed {seed} but this sweep's seed is {root_seed}; "
                    "use the same seed or another output directory"
                )

    def quarantine_damaged(self) -> list[str]:
        """Move every unreadable trial or recording file, or one holding another run, to ``quarantine/``.

        A sweep then redoes it (a recording is simulated again from its seed,
        to the same bytes).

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
        for path, scenario, run in self._recording_files():
            try:
                self.recording(scenario, run)
            except ValueError as error:
                damaged[path] = str(error)
        moved = []
        for path, reason in damaged.items():
            target = self.quarantine(path)
            self._skipped.pop(path, None)
            moved.append(f"{reason}; moved to {str(target)!r} and will be redone")
        return moved

    def migrate_legacy_names(self) -> int:
        """Rename trial files written under :meth:`legacy_trial_path` to :meth:`trial_path`; returns how many.

        A legacy file whose new name is taken (the same trial stored twice) is
        quarantined instead. Only a sweep holding the lock calls this.
        """
        moved = 0
        for path, meta in list(self._readable_trials()):
            target = self.trial_path(meta["scenario"], meta["label"], meta["run"])
            if path == target:
                continue
            if target.exists():
                self.quarantine(path)
            else:
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(path, target)
                moved += 1
            with contextlib.suppress(OSError):
                path.parent.rmdir()  # the legacy folder, once empty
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
        """Store the bound of ``scenario``; returns the file written."""
        return write_bound(self.bound_path(scenario), bound)

    def has_bound(self, scenario: str) -> bool:
        """Whether the bound of ``scenario`` is stored."""
        return self.bound_path(scenario).exists()

    def bound(self, scenario: str) -> Bound:
        """The Cramer-Rao bound of ``scenario`` over its stored recordings."""
        path = self.bound_path(scenario)
        if not path.exists():
            raise ValueError(f"no bound for scenario {scenario!r} in {str(self.path)!r}")
        return read_bound(path)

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
        """One row per stored trial, built from the trial files (columns in :mod:`filter_zoo.comparisons.store`).

        When no trial, bound or ``sweep.json`` changed since :meth:`write_summary`,
        the table it stored is returned (:mod:`~filter_zoo.comparisons.store.frames`).
        """
        return self._keyed_summary()[1]

    def _keyed_summary(self) -> tuple[str, pd.DataFrame, list[Path]]:
        """``(fingerprint, summary, trial files)``: the fingerprint of the files as listed before they were read."""
        config = self.config()
        files = list(self._trial_files())
        key = self._summary_key(files, config)
        stored = self._index.frame(key)
        if stored is not None:
            frame, skipped = stored
            for name, message in skipped.items():
                self._skipped.setdefault(self.path / name, message)
            return key, frame, files
        metas = (meta for _, meta in self._readable_trials(files))
        return key, summary_table(metas, self._bound_or_none, config), files

    def _summary_key(self, files: list[Path], config: dict[str, Any]) -> str:
        """The fingerprint of what :meth:`summary` reads: trial and bound files by name and stat, and ``sweep.json``'s part.

        That part is its seed, scenarios and estimators; not, say, a report's design record.
        """
        bounds = sorted((self.path / "bounds").glob("*.npz")) if (self.path / "bounds").is_dir() else []
        used = dumps({name: config.get(name) for name in ("root_seed", "scenarios", "estimators")})
        return fingerprint(
            [*((self._index.relative(path), stat_key(path)) for path in [*files, *bounds]), ("sweep.json", used)]
        )

    def write_summary(self) -> Path:
        """Regenerate ``summary.csv`` and ``summaries.npz`` from the trial files (atomically); only a lock holder calls it."""
        key, frame, files = self._keyed_summary()
        skipped = {self._index.relative(path): message for path, message in self._skipped.items()}
        self._index.save(files, encode_frame(frame, key, skipped))
        return atomic_write(self.summary_path, lambda stream: stream.write(frame.to_csv(index=False).encode()))

    def per_step(self, scenario: str, label: str, run: int, names: Sequence[str]) -> dict[str, np.ndarray]:
        """Only the per-step arrays ``names`` of one trial (cheaper than :meth:`trial` when a figure needs few)."""
        path = self._stored_trial_path(scenario, label, run)
        if not path.exists():
            raise ValueError(
                f"no trial for scenario {scenario!r}, estimator {label!r}, run {run} in {str(self.path)!r}"
            )
        return read_trial_arrays(path, self._read_meta(path), names)[0]

    def migrate(self) -> tuple[int, int]:
        """Bring a directory of an earlier version up to this one, under the lock: ``(renamed, re-encoded)``.

        Legacy folder names are renamed (:meth:`migrate_legacy_names`), trial
        files of earlier layouts (plain float64 members, or one member per array)
        are rewritten in this one (:mod:`~filter_zoo.comparisons.store.columns`) with their metadata kept
        as it is, damaged files are quarantined, and ``summary.csv`` and
        ``summaries.npz`` are written.
        """
        with self.lock():
            for line in self.quarantine_damaged():
                print(f"warning: {line}", file=sys.stderr)
            renamed = self.migrate_legacy_names()
            rewritten = 0
            for path, meta in list(self._readable_trials()):
                if not is_grouped(meta.get("layout")):
                    rewrite_trial(path, meta, read_trial(path, meta))
                    rewritten += 1
            self.write_summary()
        return renamed, rewritten

    def aggregate(self, confidence: float = 0.95, summary: pd.DataFrame | None = None) -> pd.DataFrame:
        """Per scenario x estimator table (:func:`filter_zoo.comparisons.measures.metrics.aggregate`) with the bound's RMS.

        ``summary``: this store's :meth:`summary` if the caller has it already (it is not modified).
        """
        return aggregate_table(self.summary() if summary is None else summary.copy(), confidence)
