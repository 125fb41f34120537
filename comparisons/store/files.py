"""The files of a results directory: JSON, and trial, bound and recording files read through size caps.

Each reader checks what it reads and raises ``ValueError`` naming the file,
so :class:`~filter_zoo.comparisons.store.ResultsStore` can skip it (and a
resumed sweep quarantine it) instead of failing. Every writer is atomic
(:func:`filter_zoo.world.files.atomic_write`).
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from filter_zoo.comparisons.measures.bound import UNCHECKED, Bound
from filter_zoo.comparisons.measures.metrics import diagnostic_shares, truth_free_scores
from filter_zoo.comparisons.store.columns import decode, decode_trial, diagnostic_names, encode_trial, is_grouped
from filter_zoo.comparisons.sweeps.trials import TrialResult
from filter_zoo.world.files import NPZ_ERRORS, atomic_write, describe_error, open_npz

#: The per-step arrays of a trial file (those of :class:`~filter_zoo.comparisons.sweeps.trials.TrialResult`).
TRIAL_ARRAYS = (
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


def json_default(value: Any) -> Any:
    """``json.dumps``'s ``default``: numpy scalars and arrays as numbers and lists, tuples and sets as lists."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, set)):
        return list(value)
    return repr(value)


def dumps(data: Any) -> str:
    """JSON text; numpy scalars and arrays become plain numbers and lists, inf/NaN are kept."""
    return json.dumps(data, default=json_default, sort_keys=True)


def config_problem(config: Any) -> str:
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


# ---------------------------------------------------------------- trial files
def write_trial(path: Path, result: TrialResult) -> Path:
    """Write one trial's arrays and metadata (metrics included) atomically to ``path``."""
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
            key: {"final": _last_finite(values), "mean": _nanmean(values)} for key, values in result.diagnostics.items()
        },
    }
    return rewrite_trial(path, meta, result)


def rewrite_trial(path: Path, meta: dict[str, Any], result: TrialResult) -> Path:
    """Write ``result``'s per-step arrays with ``meta`` (its ``"layout"`` replaced) atomically to ``path``.

    The zip holds ``meta`` (UTF-8 JSON as ``uint8``) deflated and the column groups stored as they are
    (:func:`~filter_zoo.comparisons.store.columns.encode_trial` has compressed them).
    """
    arrays = {name: getattr(result, name) for name in TRIAL_ARRAYS}
    arrays.update({_DIAGNOSTIC_PREFIX + key: values for key, values in result.diagnostics.items()})
    members, layout = encode_trial(arrays)
    meta = {**meta, "layout": layout}

    def write(stream: IO[bytes]) -> None:
        with zipfile.ZipFile(stream, "w") as archive:
            for name, array, compression in (
                ("meta", np.frombuffer(dumps(meta).encode(), dtype=np.uint8), zipfile.ZIP_DEFLATED),
                *((name, data, zipfile.ZIP_STORED) for name, data in members.items()),
            ):
                buffer = io.BytesIO()
                np.lib.format.write_array(buffer, array, allow_pickle=False)
                archive.writestr(
                    zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0)), buffer.getvalue(), compression
                )

    return atomic_write(path, write)


def meta_text(member: np.ndarray) -> str:
    """A trial file's JSON metadata: UTF-8 bytes (``uint8``), or a text array as earlier versions wrote it."""
    return member.tobytes().decode("utf-8") if member.dtype == np.uint8 else str(member)


def read_trial_meta(path: Path) -> dict[str, Any]:
    """A trial file's metadata, with the keys every reader needs (not yet checked against the file's name).

    Raises
    ------
    ValueError
        Naming the file: unreadable, or metadata missing or malformed.
    """
    try:
        with open_npz(path) as data:
            meta = json.loads(meta_text(data["meta"]))
        scenario, label, run = meta["scenario"], meta["label"], meta["run"]
        if not (isinstance(scenario, str) and isinstance(label, str) and isinstance(run, int)):
            raise ValueError("scenario, label and run must be text, text and an integer")
        for key in ("status", "error", "info", "metrics", "diagnostics", "kidnap_step"):
            meta[key]  # every reader needs these keys; a missing one is a damaged file
    except NPZ_ERRORS as error:
        raise ValueError(f"trial file {str(path)!r} is unreadable: {describe_error(error)}") from None
    return meta


#: What the summaries table kept of a layout in earlier versions (the file holds the layout itself,
#: most of a metadata record's bytes, which only a reader of the arrays needs).
LAYOUT_IN_FILE = "in-file"


def summary_record(meta: dict[str, Any]) -> dict[str, Any]:
    """``meta`` as the summaries table keeps it: a layout replaced by ``{"in_file": True, "version": N}``.

    ``N`` is the layout's version (2 for the one-member-per-array layout), so
    ``filter-zoo migrate`` knows from the table which files it must rewrite.
    """
    layout = meta.get("layout")
    if not isinstance(layout, dict):
        return meta
    return {**meta, "layout": {"in_file": True, "version": layout.get("version", 2)}}


def layout_in_file(layout: Any) -> bool:
    """Whether ``layout`` is a summaries-table record's stand-in for the layout its file holds."""
    return layout == LAYOUT_IN_FILE or (isinstance(layout, dict) and layout.get("in_file") is True)


def read_trial(path: Path, meta: dict[str, Any]) -> TrialResult:
    """The trial stored in ``path`` with its per-step arrays; ``meta`` is its checked metadata."""
    arrays, diagnostics = read_trial_arrays(path, meta, TRIAL_ARRAYS, diagnostics=True)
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


def read_trial_arrays(
    path: Path, meta: dict[str, Any], names: Sequence[str], diagnostics: bool = False
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """``(arrays, diagnostics)``: only the per-step arrays ``names`` of a trial file (and its diagnostics if asked).

    Only the column groups holding ``names`` are decompressed (in files of
    earlier versions, only their members). ``meta`` is the file's checked
    metadata; its ``"layout"`` (absent in the oldest files) says how each
    array is stored (:mod:`~filter_zoo.comparisons.store.columns`); a
    summaries-table record's stand-in (:func:`layout_in_file`) has it read
    from the file's own metadata.
    """
    layout = meta.get("layout")

    def read(data: Any, name: str) -> np.ndarray:  # an earlier version's layout: one member per array
        if not isinstance(layout, dict):
            return data[name]
        if name not in layout:
            raise ValueError(f"array {name!r} has no layout entry")
        return decode(data[name], layout[name])

    try:
        with open_npz(path) as data:
            if layout_in_file(layout):
                layout = json.loads(meta_text(data["meta"])).get("layout")
                if not isinstance(layout, dict):
                    raise ValueError("its metadata has no layout, but its summaries-table record says it has one")
            if is_grouped(layout):
                found_names = diagnostic_names(layout, _DIAGNOSTIC_PREFIX) if diagnostics else []
                read_arrays = decode_trial(lambda member: data[member], layout, [*names, *found_names])
                return (
                    {name: read_arrays[name] for name in names},
                    {name[len(_DIAGNOSTIC_PREFIX) :]: read_arrays[name] for name in found_names},
                )
            arrays = {name: read(data, name) for name in names}
            found = {
                key[len(_DIAGNOSTIC_PREFIX) :]: read(data, key)
                for key in (data.files if diagnostics else ())
                if key.startswith(_DIAGNOSTIC_PREFIX)
            }
    except NPZ_ERRORS as error:
        raise ValueError(f"trial file {str(path)!r} is unreadable: {describe_error(error)}") from None
    return arrays, found


def trial_seed(meta: dict[str, Any]) -> int | None:
    """The root seed a trial's metadata records (``None`` if it records none)."""
    info = meta.get("info")
    seed = info.get("root_seed") if isinstance(info, dict) else None
    return seed if isinstance(seed, int) and not isinstance(seed, bool) else None


# ---------------------------------------------------------------- recording identity
def read_recording_identity(path: Path) -> tuple[Any, Any]:
    """``(stamp, seed record)`` of a recording file, from its configuration alone (no per-step array is read).

    The stamp is ``extra["sweep"]``, ``{"root_seed", "scenario", "run"}``, which a
    sweep writes into every recording it simulates; the seed record is the
    recording's ``seed`` (``{"entropy", "spawn_key"}`` for a sweep's recording).
    """
    try:
        with open_npz(path) as data:
            config = json.loads(str(data["config"]))
        if not isinstance(config, dict):
            raise ValueError(f"config must be a JSON object, got {type(config).__name__}")
    except NPZ_ERRORS as error:
        raise ValueError(f"recording {str(path)!r} is unreadable: {describe_error(error)}") from None
    extra = config.get("extra")
    return (extra.get("sweep") if isinstance(extra, dict) else None), config.get("seed")


def _integer(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def recording_seed(stamp: Any, seed_record: Any) -> int | None:
    """The root seed a recording was simulated from: its stamp's, else its seed record's entropy (``None``: unknown)."""
    if isinstance(stamp, dict) and _integer(stamp.get("root_seed")) is not None:
        return int(stamp["root_seed"])
    return _integer(seed_record.get("entropy")) if isinstance(seed_record, dict) else None


def recording_identity_problem(
    path: Path, scenario: str, run: int, stamp: Any, seed_record: Any, root_seed: Any
) -> str:
    """What is wrong with a recording stored as ``scenario``'s run ``run`` of a sweep of ``root_seed`` ("" if nothing).

    A recording stamped by a sweep must carry its own scenario, run and the
    sweep's seed; one from before stamps is checked by its seed record
    (spawn key ``(0, key(world), run)``, entropy the root seed).
    """
    if isinstance(stamp, dict):
        stored_scenario, stored_run = stamp.get("scenario"), _integer(stamp.get("run"))
    else:
        key = seed_record.get("spawn_key") if isinstance(seed_record, dict) else None
        stored_scenario, stored_run = None, (_integer(key[2]) if isinstance(key, list) and len(key) == 3 else None)
    if (stored_run is not None and stored_run != run) or (stored_scenario is not None and stored_scenario != scenario):
        where = f"scenario {stored_scenario!r}" if stored_scenario is not None else "another scenario or this one"
        return (
            f"recording {str(path)!r} holds run {stored_run} of {where}, not what its name says (copied or overwritten)"
        )
    seed = recording_seed(stamp, seed_record)
    if seed is not None and _integer(root_seed) is not None and seed != root_seed:
        return f"recording {str(path)!r} was made with seed {seed}, but this sweep's seed is {root_seed}"
    return ""


def _last_finite(values: np.ndarray) -> float:
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(finite[-1]) if finite.size else math.nan


def _nanmean(values: np.ndarray) -> float:
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(finite.mean()) if finite.size else math.nan


# ---------------------------------------------------------------- bound files
def write_bound(path: Path, bound: Bound) -> Path:
    """Write a Cramer-Rao bound (times, covariance, runs, the reasons it is not one) atomically to ``path``."""

    def write(stream: IO[bytes]) -> None:
        reasons = np.array(bound.reasons, dtype=str).reshape(-1)
        np.savez(stream, times=bound.times, covariance=bound.covariance, runs=np.array(bound.runs), reasons=reasons)

    return atomic_write(path, write)


def read_bound(path: Path) -> Bound:
    """The bound stored in ``path``; ``ValueError`` naming the file if it is unreadable.

    A file written before the regularity check (no ``reasons``) says so as its reason.
    """
    try:
        with open_npz(path) as data:
            reasons = tuple(str(reason) for reason in data["reasons"]) if "reasons" in data else (UNCHECKED,)
            return Bound(times=data["times"], covariance=data["covariance"], runs=int(data["runs"]), reasons=reasons)
    except NPZ_ERRORS as error:
        raise ValueError(f"bound file {str(path)!r} is unreadable: {describe_error(error)}") from None
