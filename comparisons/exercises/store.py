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
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import IO, Any

import numpy as np

from filter_zoo.comparisons.store import dumps
from filter_zoo.world.files import atomic_write
from filter_zoo.world.recording import Recording

#: Version of the layout above.
FORMAT = 1


class MissingExercise(LookupError):
    """A stored exercise run was asked for and is not in the results directory."""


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

    # ------------------------------------------------------------ JSON
    def read_json(self, key: str) -> dict[str, Any]:
        """The JSON of ``key`` (:class:`MissingExercise` if absent)."""
        path = self.file(key, ".json")
        if not path.is_file():
            raise self._missing(path)
        return json.loads(path.read_text(encoding="utf-8"))

    def write_json(self, key: str, data: dict[str, Any]) -> Path:
        """Write ``data`` as the JSON of ``key`` atomically."""
        text = dumps(data).encode("utf-8")

        def write(stream: IO[bytes]) -> None:
            stream.write(text)

        return atomic_write(self.file(key, ".json"), write)

    # ------------------------------------------------------------ arrays
    def read_arrays(self, key: str) -> dict[str, np.ndarray]:
        """The arrays of ``key`` (:class:`MissingExercise` if absent)."""
        path = self.file(key, ".npz")
        if not path.is_file():
            raise self._missing(path)
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}

    def write_arrays(self, key: str, arrays: dict[str, Any]) -> Path:
        """Write ``arrays`` as the ``.npz`` of ``key`` atomically."""
        return atomic_write(self.file(key, ".npz"), lambda stream: np.savez(stream, **arrays))

    # ------------------------------------------------------------ recordings
    def read_recording(self, key: str) -> Recording:
        """The recording of ``key`` (:class:`MissingExercise` if absent)."""
        path = self.file(key, ".npz")
        if not path.is_file():
            raise self._missing(path)
        return Recording.load(path)

    def write_recording(self, key: str, recording: Recording) -> Path:
        """Write ``recording`` as the file of ``key`` (atomic, see :meth:`Recording.save`)."""
        path = self.file(key, ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        return recording.save(path)

    # ------------------------------------------------------------ settings
    def settings(self) -> dict[str, Any] | None:
        """The stored settings (``None`` if the exercises were never run into this directory)."""
        try:
            return self.read_json("settings")
        except MissingExercise:
            return None

    def write_settings(self, settings: dict[str, Any]) -> Path:
        """Record ``settings`` as the ones the report shows (the file is left alone if they are already)."""
        data = {"format": FORMAT, **settings}
        if self.settings() == json.loads(dumps(data)):
            return self.file("settings", ".json")
        return self.write_json("settings", data)
