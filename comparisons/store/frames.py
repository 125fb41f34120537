"""The summary table itself, kept in ``summaries.npz`` beside the metadata records, for unchanged directories.

A sweep writes the table at its end (:meth:`~filter_zoo.comparisons.store.ResultsStore.write_summary`);
``filter-zoo report DIR`` then needs exactly that table. Rebuilding it parses
every trial's metadata record (most of its cost at 10^5 trials), so the
frame is stored too, column by column, under a *fingerprint* of everything it
was computed from: each trial file's name and stat (size, mtime, inode), each
bound file's, the seed, scenarios and estimators ``sweep.json`` records (not a
report's design record, written after the table), and :data:`SUMMARY_VERSION`. A reader
recomputes the fingerprint from a listing and stats alone and uses the stored
frame only when it matches, so any trial, bound or configuration written
since, a file quarantined or added, or a change of the summary's code, makes
it rebuild the table from the records as before. The frame is stored only if
it reads back equal to itself (:meth:`pandas.DataFrame.equals`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd

#: Bump when :func:`~filter_zoo.comparisons.store.tables.summary_table` changes what it computes.
SUMMARY_VERSION = 1
PREFIX = "frame/"
_SPEC = PREFIX + "spec"


def fingerprint(entries: Iterable[tuple[str, Any]]) -> str:
    """A digest of ``(name, stat key)`` pairs (names relative to the directory), in the order given."""
    digest = hashlib.blake2b(f"summary {SUMMARY_VERSION}\n".encode(), digest_size=20)
    for name, key in entries:
        digest.update(f"{name}\t{key}\n".encode())
    return digest.hexdigest()


def _column(series: pd.Series) -> tuple[str, np.ndarray] | None:
    dtype = series.dtype
    if isinstance(dtype, pd.BooleanDtype):
        return "boolean", series.astype("Float64").to_numpy(dtype=float, na_value=np.nan)
    if isinstance(dtype, np.dtype) and dtype.kind in "fiub":
        return dtype.str, series.to_numpy()
    values = series.to_list()
    if all(isinstance(value, str) for value in values):
        return str(dtype), np.array(values, dtype=str).reshape(-1)
    return None


def encode_frame(frame: pd.DataFrame, key: str, skipped: dict[str, str]) -> dict[str, np.ndarray] | None:
    """``frame`` as ``summaries.npz`` members under fingerprint ``key`` (``None`` if it would not read back equal).

    ``skipped``: the unreadable files' messages at the time (relative name -> message).
    """
    columns: list[list[str]] = []
    members: dict[str, np.ndarray] = {}
    for index, name in enumerate(frame.columns):
        encoded = _column(frame[name])
        if encoded is None:
            return None
        kind, values = encoded
        columns.append([str(name), kind])
        members[f"{PREFIX}{index}"] = values
    spec = {"key": key, "columns": columns, "rows": len(frame), "skipped": skipped}
    members[_SPEC] = np.frombuffer(json.dumps(spec).encode(), dtype=np.uint8)
    decoded = decode_frame(members, key)
    if decoded is None or not decoded[0].equals(frame) or list(decoded[0].columns) != list(frame.columns):
        return None
    return members


def decode_frame(members: Any, key: str) -> tuple[pd.DataFrame, dict[str, str]] | None:
    """``(frame, skipped)`` stored in ``members`` (a mapping of member arrays) if stored under ``key``, else ``None``."""
    try:
        spec = json.loads(np.asarray(members[_SPEC]).tobytes())
        if not isinstance(spec, dict) or spec.get("key") != key:
            return None
        data: dict[str, Any] = {}
        for index, (name, kind) in enumerate(spec["columns"]):
            values = np.asarray(members[f"{PREFIX}{index}"])
            if len(values) != spec["rows"]:
                return None
            if kind == "boolean":
                data[name] = pd.array(values.astype(float), dtype="Float64").astype("boolean")  # NaN -> NA
            elif kind.startswith(("<", ">", "|")):
                data[name] = values.astype(np.dtype(kind), copy=False)
            else:
                data[name] = pd.array(values.tolist(), dtype=kind)
        skipped = spec.get("skipped", {})
        if not isinstance(skipped, dict):
            return None
        return pd.DataFrame(data, index=pd.RangeIndex(spec["rows"])), skipped
    except (KeyError, TypeError, ValueError):
        return None
