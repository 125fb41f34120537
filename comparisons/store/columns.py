"""How a trial file stores its per-step arrays: typed columns in two xz-compressed groups.

A trial file (``DIR/trials/<scenario>/<label>/run-<i>.npz``) is a zip holding
the JSON ``meta`` (deflated) and two ``uint8`` members, ``columns/figures``
(``times``, ``true_poses``, ``means``, ``covs``: what the report's figures
read) and ``columns/others`` (step timings, diagnostics, particle snapshots),
each an xz stream of its arrays' bytes one after another. Each array's bytes
are *shuffled* (every value's first byte, then every second byte, ...), which
puts the slowly varying high bytes together for the compressor. Reading one
array decompresses its group only. The metadata's ``"layout"`` (``version``
:data:`FORMAT`) records each array's codec, dtype, shape, group and byte
range, and reading restores ``float64`` arrays of the original shapes.

Precision (why it is enough: every table number is computed from the float64
arrays before they are written and stored in the metadata; the per-step arrays
only feed figures):

* ``times`` and ``snapshot_steps`` are exact.
* ``means`` are fixed point to :data:`QUANTUM` (10 micrometres, 10 microradians;
  off by at most half of it), stored as step-to-step differences;
  ``true_poses`` as their offsets from the stored means, to the same quantum,
  so a stored estimation error is within one quantum of the true one.
  An array with a non-finite value or one too large for 32-bit steps
  is stored as float32 instead (relative error <= 2**-24; the truth float64).
* ``covs``: each 3 x 3 as its log standard deviations and its three
  correlation coefficients, fixed point to :data:`COV_QUANTUM` = 2**-12 and
  stored as step-to-step differences. Each variance is within 2**-12 = 2.4e-4
  of itself (relative), each covariance within 2**-11 = 4.9e-4 of the product
  of the two standard deviations, and every matrix read back is symmetric and
  positive definite (checked when written). A covariance for which that check
  fails (a correlation within about a quantum of +-1), or that is not finite
  with positive variances at every step, is stored as the upper triangle of
  each matrix, rounded as below.
* The particle snapshots' poses and weights and every other non-integer array: float32 rounded
  to nearest with :data:`ROUNDED_BITS` significant bits, relative error <= 2**-11 = 4.9e-4.
* The step timings: :data:`TIMING_BITS` significant bits, relative error <= 2**-8 (0.4 % of a
  step's cost, below a single step's timer noise; the tables' costs come from the timing pass).
* An array whose finite values are all integers below 2**24 (the counters among the
  diagnostics) is float32, exact.

Files of earlier versions are still read: a ``"layout"`` of name -> entry (one
deflated member per array, the same entries without groups), or none at all
(plain float64 members).
"""

from __future__ import annotations

import lzma
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeGuard

import numpy as np

#: Version of the trial-file layout this module writes.
FORMAT = 3
#: The group each array named here goes to; every other array is in :data:`OTHERS`.
FIGURES = "figures"
OTHERS = "others"
FIGURE_ARRAYS = ("times", "true_poses", "means", "covs")
#: Zip member of a group's xz stream.
MEMBER_PREFIX = "columns/"
#: Fixed-point step of the means and of the truth's offsets from them (metres; radians for the heading).
QUANTUM = 1e-5
#: Fixed-point step of the covariances' log standard deviations and normalised Cholesky rows.
COV_QUANTUM = 2.0**-12
#: Significant bits kept (of float32's 24) in rounded arrays, and in the step timings.
ROUNDED_BITS = 11
TIMING_BITS = 8
TIMINGS = ("predict_wall", "predict_cpu", "update_wall", "update_cpu")
#: Arrays kept exactly as they are.
EXACT = ("times", "snapshot_steps")
_UPPER = np.triu_indices(3)
_UPPER_OFF = np.triu_indices(3, 1)
# xz with a 1 MiB dictionary (a group is at most a few hundred kilobytes): preset 6's ratio at a
# fraction of its memory, so many workers can compress at once.
_XZ_FILTERS = [{"id": lzma.FILTER_LZMA2, "preset": 6, "dict_size": 1 << 20}]
_INT32 = 2**31 - 1


def _round(values: np.ndarray, bits: int) -> np.ndarray:
    """float32 ``values`` rounded to nearest with ``bits`` significant bits (ties away from zero, on the magnitude)."""
    drop = 24 - bits
    words = values.astype(np.float32).view(np.uint32).astype(np.uint64)
    finite = np.isfinite(values)
    rounded = (((words + (1 << (drop - 1))) >> drop) << drop).astype(np.uint32).view(np.float32)
    # inf and NaN keep their bit patterns; a value rounded up past float32's range stays finite.
    keep = ~finite | ~np.isfinite(rounded)
    return np.where(keep, values.astype(np.float32), rounded)


def _shuffle(values: np.ndarray) -> np.ndarray:
    data = np.ascontiguousarray(values)
    return np.ascontiguousarray(data.view(np.uint8).reshape(-1, data.dtype.itemsize).T).reshape(-1)


def _unshuffle(data: np.ndarray, dtype: np.dtype, shape: tuple[int, ...]) -> np.ndarray:
    itemsize = dtype.itemsize
    count = int(np.prod(shape, dtype=np.int64))
    if data.dtype != np.uint8 or data.size != count * itemsize:
        raise ValueError(f"holds {data.size} bytes, not the {count * itemsize} its layout says")
    return np.ascontiguousarray(data.reshape(itemsize, count).T).view(dtype).reshape(shape)


def _quanta(values: np.ndarray, quantum: float) -> np.ndarray | None:
    """``values`` rounded to whole ``quantum`` steps, as int64; ``None`` if some is not finite or beyond int32."""
    with np.errstate(invalid="ignore", over="ignore"):
        quanta = np.round(values / quantum)
    if not np.isfinite(quanta).all() or np.abs(quanta).max(initial=0.0) > _INT32:
        return None
    return quanta.astype(np.int64)


def _differences(values: np.ndarray, quantum: float) -> np.ndarray | None:
    """``values`` (T, ...) in ``quantum`` steps, differenced along time, as int32; ``None`` if they do not fit.

    :func:`numpy.cumsum` of the result times ``quantum`` restores them to half a quantum.
    """
    quanta = _quanta(values, quantum)
    if quanta is None:
        return None
    steps = np.diff(quanta, axis=0, prepend=np.zeros_like(quanta[:1]))
    return steps.astype(np.int32) if np.abs(steps).max(initial=0) <= _INT32 else None


def _steps(values: np.ndarray, base: np.ndarray | None) -> np.ndarray | None:
    """``values`` in :data:`QUANTUM` steps as int32 (differences along time, or offsets from ``base``), if they fit."""
    if base is None:
        return _differences(values, QUANTUM)
    with np.errstate(invalid="ignore", over="ignore"):
        difference = values - base
    offsets = _quanta(difference, QUANTUM)
    return None if offsets is None else offsets.astype(np.int32)


def encode(name: str, values: np.ndarray, base: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, Any]]:
    """``(shuffled bytes, layout entry)`` of one per-step array named ``name``.

    ``base``: for ``true_poses``, the means as :func:`decode` restores them (the
    truth is stored as offsets from them); ``None`` otherwise.
    """
    array = np.asarray(values)
    entry: dict[str, Any] = {"dtype": str(array.dtype), "shape": list(array.shape)}
    if name == "covs" and array.ndim == 3 and array.shape[1:] == (3, 3):
        factors = _correlation_steps(array)
        if factors is not None:
            entry.update(codec="correlation", quantum=COV_QUANTUM, stored="int32", stored_shape=list(factors.shape))
            return _shuffle(factors), entry
        array = array[:, _UPPER[0], _UPPER[1]]
        entry["packed"] = True
    if array.dtype.kind == "f" and name not in EXACT:
        offsets = name == "true_poses" and base is not None
        steps = _steps(array, base) if (name == "means" or offsets) and array.ndim == 2 else None
        if steps is not None:
            array = steps
            entry.update(codec="offset" if base is not None else "difference", quantum=QUANTUM)
        elif name == "true_poses":
            pass  # not representable as offsets from the means: the truth stays exact
        elif _integral(array):
            array = array.astype(np.float32)
        else:
            bits = TIMING_BITS if name in TIMINGS else ROUNDED_BITS
            array = _round(array, bits) if name != "means" else array.astype(np.float32)
    entry["stored"] = str(array.dtype)
    entry["stored_shape"] = list(array.shape)
    return _shuffle(array), entry


def _correlation_steps(covs: np.ndarray) -> np.ndarray | None:
    """``(T, 6)`` int32 step differences, in COV_QUANTUM, of ``log sigma_i`` (3) and ``rho_01, rho_02, rho_12`` (3).

    ``None`` when some matrix is not finite with positive variances, or when
    some matrix read back would not be positive definite (a correlation within a
    quantum or so of +-1): the caller stores rounded entries instead.
    """
    if not np.isfinite(covs).all():
        return None
    variances = np.diagonal(covs, axis1=1, axis2=2)
    if not (variances > 0).all():
        return None
    deviations = np.sqrt(variances)
    correlations = covs / (deviations[:, :, None] * deviations[:, None, :])
    params = np.concatenate([np.log(deviations), correlations[:, _UPPER_OFF[0], _UPPER_OFF[1]]], axis=1)
    steps = _differences(params, COV_QUANTUM)
    if steps is None:
        return None
    try:
        np.linalg.cholesky(_covariances(steps, COV_QUANTUM))
    except np.linalg.LinAlgError:
        return None
    return steps


def _covariances(steps: np.ndarray, quantum: float) -> np.ndarray:
    """The ``(T, 3, 3)`` covariances :func:`_correlation_steps` stored as ``steps``."""
    params = np.cumsum(steps.astype(np.int64), axis=0) * quantum
    correlations = np.tile(np.eye(3), (len(params), 1, 1))
    correlations[:, _UPPER_OFF[0], _UPPER_OFF[1]] = params[:, 3:]
    correlations[:, _UPPER_OFF[1], _UPPER_OFF[0]] = params[:, 3:]
    deviations = np.exp(params[:, :3])
    return correlations * (deviations[:, :, None] * deviations[:, None, :])  # this order: exactly symmetric


def _integral(array: np.ndarray) -> bool:
    finite = array[np.isfinite(array)]
    return bool(np.all((finite == np.round(finite)) & (np.abs(finite) < 2**24)))


def decode(data: np.ndarray, entry: dict[str, Any], base: np.ndarray | None = None) -> np.ndarray:
    """The array :func:`encode` stored as ``data`` with ``entry``, in its original dtype and shape.

    ``base``: the decoded means, for an entry of codec ``"offset"``.

    Raises
    ------
    ValueError
        The layout entry is malformed or does not match the stored bytes.
    """
    try:
        stored = np.dtype(entry["stored"])
        dtype = np.dtype(entry["dtype"])
        shape = tuple(int(n) for n in entry["shape"])
        stored_shape = tuple(int(n) for n in entry["stored_shape"])
        codec = entry.get("codec", "plain")
        quantum = float(entry.get("quantum", 1.0))
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"layout entry {entry!r} is malformed ({error})") from None
    if stored.kind not in "fiub" or dtype.kind not in "fiub":
        raise ValueError(f"layout entry {entry!r} names a dtype that is not numeric")
    raw = _unshuffle(np.asarray(data), stored, stored_shape)
    if codec == "correlation":
        if len(shape) != 3 or shape[1:] != (3, 3) or stored_shape != (shape[0], 6):
            raise ValueError(f"layout entry {entry!r}: correlation steps must be (T, 6) for (T, 3, 3)")
        return _covariances(raw, quantum).astype(dtype)
    if codec == "difference":
        array = (np.cumsum(raw.astype(np.int64), axis=0) * quantum).astype(dtype)
    elif codec == "offset":
        if base is None or base.shape != stored_shape:
            raise ValueError(f"layout entry {entry!r}: offsets need the means of shape {stored_shape}")
        array = (base + raw.astype(np.int64) * quantum).astype(dtype)
    elif codec == "plain":
        array = raw.astype(dtype)
    else:
        raise ValueError(f"layout entry {entry!r} names an unknown codec {codec!r}")
    if entry.get("packed"):
        if len(shape) != 3 or shape[1:] != (3, 3) or stored_shape != (shape[0], 6):
            raise ValueError(f"layout entry {entry!r}: a packed covariance must be (T, 6) for (T, 3, 3)")
        full = np.empty(shape, dtype=dtype)
        full[:, _UPPER[0], _UPPER[1]] = array
        full[:, _UPPER[1], _UPPER[0]] = array
        return full
    if stored_shape != shape:
        raise ValueError(f"layout entry {entry!r}: stored shape differs from the array's")
    return array


def group_of(name: str) -> str:
    """The group an array is stored in (:data:`FIGURES` or :data:`OTHERS`)."""
    return FIGURES if name in FIGURE_ARRAYS else OTHERS


def encode_trial(arrays: Mapping[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """``(zip members, layout)`` of a trial's per-step arrays: one xz stream per group (see the module's text)."""
    chunks: dict[str, list[bytes]] = {FIGURES: [], OTHERS: []}
    sizes = dict.fromkeys(chunks, 0)
    entries: dict[str, dict[str, Any]] = {}
    means = None
    # The means first: the truth is stored relative to them as they will be read back.
    for name in sorted(arrays, key=lambda key: key != "means"):
        base = means if name == "true_poses" and means is not None and means.shape == np.shape(arrays[name]) else None
        data, entry = encode(name, arrays[name], base)
        if name == "means":
            means = decode(data, entry)
        group = group_of(name)
        entry.update(group=group, offset=sizes[group], size=int(data.size))
        chunks[group].append(data.tobytes())
        sizes[group] += int(data.size)
        entries[name] = entry
    members = {
        MEMBER_PREFIX + group: np.frombuffer(lzma.compress(b"".join(parts), filters=_XZ_FILTERS), dtype=np.uint8)
        for group, parts in chunks.items()
    }
    layout = {"version": FORMAT, "groups": sizes, "arrays": entries}
    return members, layout


def is_grouped(layout: Any) -> TypeGuard[dict[str, Any]]:
    """Whether ``layout`` is this module's (:func:`encode_trial`), not an earlier version's one entry per member."""
    return isinstance(layout, dict) and layout.get("version") == FORMAT


def decode_trial(
    member: Callable[[str], np.ndarray], layout: dict[str, Any], names: Sequence[str]
) -> dict[str, np.ndarray]:
    """The arrays ``names`` of a trial whose :func:`encode_trial` layout is ``layout``.

    ``member(name)`` reads one zip member. Only the groups holding ``names``
    (and the means, for the truth) are decompressed, each at most to the size
    its layout declares.

    Raises
    ------
    ValueError
        An array the layout does not list, a group that does not decompress to its declared size, a malformed entry.
    """
    entries, sizes = layout.get("arrays"), layout.get("groups")
    if not isinstance(entries, dict) or not isinstance(sizes, dict):
        raise ValueError("its layout has no arrays or groups")
    groups: dict[str, np.ndarray] = {}
    decoded: dict[str, np.ndarray] = {}

    def group(name: str) -> np.ndarray:
        if name not in groups:
            size = sizes.get(name)
            if isinstance(size, bool) or not isinstance(size, int) or size < 0:
                raise ValueError(f"group {name!r} has no valid size in its layout")
            decompressor = lzma.LZMADecompressor()
            try:
                data = decompressor.decompress(member(MEMBER_PREFIX + name).tobytes(), max_length=size + 1)
            except lzma.LZMAError as error:
                raise ValueError(f"group {name!r} is not a valid xz stream ({error})") from None
            if len(data) != size or not decompressor.eof:
                raise ValueError(f"group {name!r} decompresses to other than the {size} bytes its layout says")
            groups[name] = np.frombuffer(data, dtype=np.uint8)
        return groups[name]

    def read(name: str) -> np.ndarray:
        # Each array decoded once: the means are also the base of the truth's offsets.
        if name not in decoded:
            decoded[name] = decode_one(name)
        return decoded[name]

    def decode_one(name: str) -> np.ndarray:
        entry = entries.get(name)
        if not isinstance(entry, dict):
            raise ValueError(f"array {name!r} has no layout entry")
        try:
            start, size = int(entry["offset"]), int(entry["size"])
            data = group(str(entry["group"]))[start : start + size]
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"layout entry of {name!r} is malformed ({error})") from None
        base = read("means") if entry.get("codec") == "offset" else None
        return decode(data, entry, base)

    return {name: read(name) for name in names}


def diagnostic_names(layout: dict[str, Any], prefix: str) -> list[str]:
    """The arrays of a grouped ``layout`` whose names start with ``prefix``."""
    entries = layout.get("arrays")
    return [name for name in entries if name.startswith(prefix)] if isinstance(entries, dict) else []
