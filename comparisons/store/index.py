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

from filter_zoo.comparisons.store.frames import PREFIX as FRAME_PREFIX
from filter_zoo.comparisons.store.frames import decode_frame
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
    """The table of one results directory, loaded on first use, kept in memory with the parsed metadata.

    A row's JSON text stays a slice of the loaded table's blob until the table
    is saved again; the rows are parsed at the first lookup, all in one call.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self._root_prefix = os.fspath(self.root) + os.sep
        self._blob = b""
        #: name -> (stat key, JSON text, or (start, end) in ``_blob``)
        self._rows: dict[str, tuple[Key, str | tuple[int, int]]] | None = None
        self._parsed: dict[str, tuple[Key, dict[str, Any]]] = {}
        self._parsed_all = False
        #: The stored summary frame's members (:mod:`~filter_zoo.comparisons.store.frames`), if any.
        self._frame: dict[str, np.ndarray] = {}

    @property
    def path(self) -> Path:
        """The table's file, ``DIR/summaries.npz``."""
        return self.root / INDEX_NAME

    def _load(self) -> dict[str, tuple[Key, str | tuple[int, int]]]:
        if self._rows is None:
            self._rows = {}
            if self.path.exists():
                try:
                    with open_npz(self.path, MAX_INDEX_BYTES) as data:
                        names, keys = data["paths"], data["keys"]
                        offsets, self._blob = data["offsets"], data["meta"].tobytes()
                        self._frame = {name: data[name] for name in data.files if name.startswith(FRAME_PREFIX)}
                    if keys.shape != (len(names), 3) or offsets.shape != (len(names) + 1,):
                        raise ValueError("columns of different lengths")
                    bounds = offsets.tolist()
                    for i, (name, key) in enumerate(zip(names.tolist(), keys.tolist())):
                        self._rows[name] = ((key[0], key[1], key[2]), (bounds[i], bounds[i + 1]))
                except NPZ_ERRORS:
                    # A cache: a damaged table is rebuilt from the trial files.
                    self._rows, self._blob, self._frame = {}, b"", {}
        return self._rows

    def frame(self, key: str) -> tuple[Any, dict[str, str]] | None:
        """``(summary frame, skipped files)`` stored under fingerprint ``key``, or ``None``."""
        self._load()
        return decode_frame(self._frame, key) if self._frame else None

    def _text(self, stored: str | tuple[int, int]) -> bytes:
        return stored.encode("utf-8") if isinstance(stored, str) else self._blob[stored[0] : stored[1]]

    def _parse_all(self) -> None:
        """Parse every row's JSON in one call (a third faster than one call per row); a bad row leaves all to :meth:`meta`."""
        if self._parsed_all:
            return
        self._parsed_all = True
        rows = self._rows or {}
        try:
            parsed = json.loads(b"[" + b",".join(self._text(stored) for _, stored in rows.values()) + b"]")
        except ValueError:
            return
        if len(parsed) == len(rows):
            for (name, (key, _)), meta in zip(rows.items(), parsed):
                if isinstance(meta, dict):
                    self._parsed.setdefault(name, (key, meta))

    def meta(self, path: Path, key: Key) -> dict[str, Any] | None:
        """The stored metadata of ``path`` if its row's stat is ``key`` (else ``None``: read the file)."""
        name = self.relative(path)
        rows = self._load()
        self._parse_all()
        parsed = self._parsed.get(name)
        if parsed is not None and parsed[0] == key:
            return parsed[1]
        row = rows.get(name)
        if row is None or row[0] != key:
            return None
        try:
            meta = json.loads(self._text(row[1]))
        except ValueError:
            return None
        if not isinstance(meta, dict):
            return None
        self._parsed[name] = (key, meta)
        return meta

    def put(self, path: Path, key: Key, meta: dict[str, Any], text: str) -> None:
        """Remember ``path``'s metadata (``text`` its JSON) as of stat ``key``."""
        name = self.relative(path)
        self._load()[name] = (key, text)
        self._parsed[name] = (key, meta)

    def save(self, paths: list[Path], frame: dict[str, np.ndarray] | None = None) -> Path:
        """Write the rows of ``paths`` (those still matching their file) atomically; returns the table's path.

        ``frame``: the summary frame's members (:func:`~filter_zoo.comparisons.store.frames.encode_frame`).
        """
        rows = self._load()
        kept = []
        for path in paths:
            name = self.relative(path)
            if name in rows and rows[name][0] == stat_key(path):
                kept.append((name, rows[name][0], self._text(rows[name][1])))
        offsets = np.zeros(len(kept) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum([len(text) for _, _, text in kept], dtype=np.int64)
        columns: dict[str, Any] = {  # Any: see the same note in store.files
            "paths": np.array([name for name, _, _ in kept], dtype=str),
            "keys": np.array([key for _, key, _ in kept], dtype=np.int64).reshape(len(kept), 3),
            "offsets": offsets,
            "meta": np.frombuffer(b"".join(text for _, _, text in kept), dtype=np.uint8),
            **(frame or {}),
        }

        def write(stream: IO[bytes]) -> None:
            np.savez_compressed(stream, **columns)

        self._frame = dict(frame or {})
        return atomic_write(self.path, write)

    def relative(self, path: Path) -> str:
        """``path``'s name relative to the directory, as the table keys its rows."""
        text, prefix = os.fspath(path), self._root_prefix
        # A file under the root (every trial file) by slicing; relpath only for another spelling of the path.
        return text[len(prefix) :] if text.startswith(prefix) else os.path.relpath(path, self.root)
