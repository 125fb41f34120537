"""``DIR/summaries.npz``: every trial file's metadata (metrics included) in one table, keyed by the file's stat.

The summary of a sweep needs each trial's metadata, not its per-step arrays;
reading it from 10^5 trial files costs a file open and a decompression each.
This table holds, per trial file, its path (relative to ``DIR``), size,
modification time and inode, and its metadata's JSON text (one UTF-8 blob with
offsets). A file whose stat still matches its row is not opened; any other
is read and its row replaced. The table is a cache of the trial files, never
their substitute: a damaged or missing table is ignored and rebuilt, and a
trial file moved (quarantined) or rewritten no longer matches its row. A
sweep writes it at its end, under the lock (readers never write into ``DIR``);
``filter-zoo migrate DIR`` writes it for a directory of an earlier version.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import IO, Any

import numpy as np

from filter_zoo.world.files import NPZ_ERRORS, atomic_write, open_npz

INDEX_NAME = "summaries.npz"
#: Cap on the table's arrays when read (bytes): 10^6 trials of 4 KB of metadata each.
MAX_INDEX_BYTES = 4 * 2**30

Key = tuple[int, int, int]


def stat_key(path: Path) -> Key | None:
    """``(size, mtime_ns, inode)`` of ``path`` (``None`` if it is gone)."""
    try:
        stat = path.stat()
    except OSError:
        return None
    return stat.st_size, stat.st_mtime_ns, stat.st_ino


class TrialIndex:
    """The table of one results directory, loaded on first use, kept in memory with the parsed metadata."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self._rows: dict[str, tuple[Key, str]] | None = None
        self._parsed: dict[str, tuple[Key, dict[str, Any]]] = {}

    @property
    def path(self) -> Path:
        """The table's file, ``DIR/summaries.npz``."""
        return self.root / INDEX_NAME

    def _load(self) -> dict[str, tuple[Key, str]]:
        if self._rows is None:
            self._rows = {}
            if self.path.exists():
                try:
                    with open_npz(self.path, MAX_INDEX_BYTES) as data:
                        names, keys = data["paths"], data["keys"]
                        offsets, blob = data["offsets"], data["meta"].tobytes()
                    if keys.shape != (len(names), 3) or offsets.shape != (len(names) + 1,):
                        raise ValueError("columns of different lengths")
                    for i, name in enumerate(names.tolist()):
                        key = (int(keys[i, 0]), int(keys[i, 1]), int(keys[i, 2]))
                        self._rows[name] = (key, blob[offsets[i] : offsets[i + 1]].decode("utf-8"))
                except (*NPZ_ERRORS, UnicodeDecodeError):
                    self._rows = {}  # a cache: a damaged table is rebuilt from the trial files
        return self._rows

    def meta(self, path: Path, key: Key) -> dict[str, Any] | None:
        """The stored metadata of ``path`` if its row's stat is ``key`` (else ``None``: read the file)."""
        name = self._name(path)
        parsed = self._parsed.get(name)
        if parsed is not None and parsed[0] == key:
            return parsed[1]
        row = self._load().get(name)
        if row is None or row[0] != key:
            return None
        try:
            meta = json.loads(row[1])
        except ValueError:
            return None
        if not isinstance(meta, dict):
            return None
        self._parsed[name] = (key, meta)
        return meta

    def put(self, path: Path, key: Key, meta: dict[str, Any], text: str) -> None:
        """Remember ``path``'s metadata (``text`` its JSON) as of stat ``key``."""
        name = self._name(path)
        self._load()[name] = (key, text)
        self._parsed[name] = (key, meta)

    def save(self, paths: list[Path]) -> Path:
        """Write the rows of ``paths`` (those still matching their file) atomically; returns the table's path."""
        rows = self._load()
        kept = []
        for path in paths:
            name = self._name(path)
            if name in rows and rows[name][0] == stat_key(path):
                kept.append((name, *rows[name]))
        texts = [text.encode("utf-8") for _, _, text in kept]
        offsets = np.zeros(len(kept) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum([len(text) for text in texts], dtype=np.int64)
        columns: dict[str, Any] = {  # Any: see the same note in store.files
            "paths": np.array([name for name, _, _ in kept], dtype=str),
            "keys": np.array([key for _, key, _ in kept], dtype=np.int64).reshape(len(kept), 3),
            "offsets": offsets,
            "meta": np.frombuffer(b"".join(texts), dtype=np.uint8),
        }

        def write(stream: IO[bytes]) -> None:
            np.savez_compressed(stream, **columns)

        return atomic_write(self.path, write)

    def _name(self, path: Path) -> str:
        return os.path.relpath(path, self.root)
