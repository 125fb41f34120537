"""Where the assignment's exercises keep their runs: ``DIR/exercises/`` beside a sweep's results.

Layout (every file written atomically, so a run killed at any moment leaves
whole files only; a run whose file exists is not computed again)::

    DIR/exercises/
        settings.json                    the settings the report shows (see exercise_settings)
        integration/<key>.npz            one Exercise 1 integration (times, states, evaluations, error)
        integration/reference_<key>.npz  the dense solve_ivp reference of one system
        control/path_<key>.npz           one Exercise 2 path (a Recording file)
        control/runs/<key>.json          one Exercise 2 robustness run: metrics, start, seeds

Keys spell out every setting a run depends on (step, duration, noise level,
root seed, seed index, ...), so runs of other settings sit beside each other
and adding settings or runs later computes only the new ones.

Damaged files are handled as a sweep's trials are. Every file is read
through a size cap (:data:`MAX_JSON_BYTES`, and
:func:`~filter_zoo.world.files.open_npz`'s on arrays) and checked against
what its exercise needs (keys, array shapes, and the seed and run its name
says); anything wrong raises :class:`DamagedExercise`, one line naming the
file. A report skips what is damaged and says so; ``filter-zoo exercises``
moves it to ``DIR/quarantine/exercises/`` and computes it again
(:meth:`ExerciseStore.stored`).
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any, TypeVar

import numpy as np

from filter_zoo.comparisons.store import dumps
from filter_zoo.world.files import NPZ_ERRORS, atomic_write, describe_error, open_npz
from filter_zoo.world.recording import Recording

#: Version of the layout above.
FORMAT = 1
#: Largest exercise JSON file read (bytes); the stored ones are under 2 kB.
MAX_JSON_BYTES = 1_000_000
#: An array's expected shape: ints are exact sizes, strings name sizes every array of the file must agree on.
Shape = tuple[int | str, ...]
T = TypeVar("T")


class MissingExercise(LookupError):
    """A stored exercise run was asked for and is not in the results directory."""


class DamagedExercise(ValueError):
    """A stored exercise file that cannot be used (unreadable, too large, malformed); the message names it."""


def _file_name(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=,+/-]+", "-", key).strip("-")


class ExerciseStore:
    """The ``exercises/`` folder of a results directory.

    Parameters
    ----------
    results : path-like
        The results directory (the folder is ``results/exercises``).
    """

    def __init__(self, results: str | os.PathLike) -> None:
        self.path = Path(results) / "exercises"

    def __repr__(self) -> str:
        return f"ExerciseStore({str(self.path)!r})"

    def file(self, key: str, suffix: str) -> Path:
        """The file of ``key`` (``/`` in a key makes sub-folders)."""
        return self.path / f"{_file_name(key)}{suffix}"

    def _missing(self, path: Path) -> MissingExercise:
        return MissingExercise(f"exercise result {str(path)!r} is not stored")

    def _damaged(self, path: Path, problem: str) -> DamagedExercise:
        return DamagedExercise(f"exercise file {str(path)!r} is damaged: {problem}")

    def stored(self, key: str, suffix: str, read: Callable[[], T], compute: bool) -> T | None:
        """``read()`` of the stored file of ``key``, or ``None`` when it is to be computed.

        With ``compute=False`` (a report) a missing file raises
        :class:`MissingExercise` and a damaged one :class:`DamagedExercise`.
        With ``compute=True`` a missing file gives ``None``, and so does a
        damaged one, after it is moved to ``quarantine/`` with a warning on
        stderr naming it.
        """
        path = self.file(key, suffix)
        if not path.is_file():
            if compute:
                return None
            raise self._missing(path)
        try:
            return read()
        except DamagedExercise as error:
            if not compute:
                raise
            target = self.quarantine(path)
            print(f"filter-zoo: warning: {error}; moved to {str(target)!r} and will be redone", file=sys.stderr)
            return None

    def quarantine(self, path: Path) -> Path:
        """Move ``path`` (in this folder) to ``RESULTS/quarantine/exercises/`` under the same relative path."""
        relative = Path(path).relative_to(self.path)
        target = self.path.parent / "quarantine" / "exercises" / relative
        suffix = 0
        while target.exists():
            suffix += 1
            target = target.with_name(f"{relative.name}.{suffix}")
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(path, target)
        return target

    # ------------------------------------------------------------ JSON
    def read_json(self, key: str, required: tuple[str, ...] = ()) -> dict[str, Any]:
        """The JSON object of ``key``, with at least the ``required`` keys.

        Raises
        ------
        MissingExercise
            No such file.
        DamagedExercise
            Larger than :data:`MAX_JSON_BYTES`, not UTF-8 JSON, not an object, or a required key missing.
        """
        path = self.file(key, ".json")
        if not path.is_file():
            raise self._missing(path)
        try:
            size = path.stat().st_size
            if size > MAX_JSON_BYTES:
                raise ValueError(f"{size} bytes, above the cap of {MAX_JSON_BYTES}")
            data = json.loads(path.read_bytes().decode("utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
            raise self._damaged(path, describe_error(error)) from None
        if not isinstance(data, dict):
            raise self._damaged(path, f"not a JSON object but {type(data).__name__}")
        missing = [name for name in required if name not in data]
        if missing:
            raise self._damaged(path, f"missing key {missing[0]!r}")
        return data

    def write_json(self, key: str, data: dict[str, Any]) -> Path:
        """Write ``data`` as the JSON of ``key`` atomically."""
        text = dumps(data).encode("utf-8")

        def write(stream: IO[bytes]) -> None:
            stream.write(text)

        return atomic_write(self.file(key, ".json"), write)

    # ------------------------------------------------------------ arrays
    def read_arrays(
        self, key: str, shapes: Mapping[str, Shape] | None = None, optional: Mapping[str, Shape] | None = None
    ) -> dict[str, np.ndarray]:
        """The arrays of ``key``, each of ``shapes`` present, numeric and of its shape (``optional`` ones if present).

        Raises
        ------
        MissingExercise
            No such file.
        DamagedExercise
            Unreadable, above :func:`~filter_zoo.world.files.open_npz`'s cap, or an array missing or malformed.
        """
        path = self.file(key, ".npz")
        if not path.is_file():
            raise self._missing(path)
        try:
            with open_npz(path) as data:
                arrays = {name: data[name] for name in data.files}
        except NPZ_ERRORS as error:
            raise self._damaged(path, describe_error(error)) from None
        sizes: dict[str, int] = {}
        for name, shape in {**(shapes or {}), **{k: v for k, v in (optional or {}).items() if k in arrays}}.items():
            if name not in arrays:
                raise self._damaged(path, f"missing array {name!r}")
            array = arrays[name]
            if array.dtype.kind not in "biuf" or array.ndim != len(shape):
                raise self._damaged(
                    path, f"array {name!r} must be numeric of {len(shape)} dimensions, got {array.dtype} {array.shape}"
                )
            for size, expected in zip(array.shape, shape):
                if (sizes.setdefault(expected, size) if isinstance(expected, str) else expected) != size:
                    raise self._damaged(
                        path, f"array {name!r} has shape {array.shape}, which does not fit the file's others"
                    )
        return arrays

    def write_arrays(self, key: str, arrays: dict[str, Any]) -> Path:
        """Write ``arrays`` as the ``.npz`` of ``key`` atomically."""
        return atomic_write(self.file(key, ".npz"), lambda stream: np.savez(stream, **arrays))

    def check(self, key: str, suffix: str, problem: str) -> None:
        """Raise :class:`DamagedExercise` for the file of ``key`` if ``problem`` says anything is wrong with it."""
        if problem:
            raise self._damaged(self.file(key, suffix), problem)

    # ------------------------------------------------------------ recordings
    def read_recording(self, key: str) -> Recording:
        """The recording of ``key`` (:class:`MissingExercise` if absent, :class:`DamagedExercise` if unreadable)."""
        path = self.file(key, ".npz")
        if not path.is_file():
            raise self._missing(path)
        try:
            return Recording.load(path)
        except ValueError as error:  # its message names the file already
            raise DamagedExercise(f"exercise {error}") from None

    def write_recording(self, key: str, recording: Recording) -> Path:
        """Write ``recording`` as the file of ``key`` (atomic, see :meth:`Recording.save`)."""
        path = self.file(key, ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        return recording.save(path)

    # ------------------------------------------------------------ settings
    def settings(self) -> dict[str, Any] | None:
        """The stored settings (``None`` if the exercises were never run into this directory).

        Raises
        ------
        DamagedExercise
            ``settings.json`` is unreadable, or its exercises are not tables.
        """
        try:
            data = self.read_json("settings", required=("exercise1", "exercise2"))
        except MissingExercise:
            return None
        for name in ("exercise1", "exercise2", "exercise3"):
            if name in data and not isinstance(data[name], dict):
                raise self._damaged(self.file("settings", ".json"), f"{name} must be a table of settings")
        return data

    def write_settings(self, settings: dict[str, Any]) -> Path:
        """Record ``settings`` as the ones the report shows (the file is left alone if they are already)."""
        data = {"format": FORMAT, **settings}
        try:
            current = self.settings()
        except DamagedExercise:
            current = None  # replaced just below
        if current == json.loads(dumps(data)):
            return self.file("settings", ".json")
        return self.write_json("settings", data)
