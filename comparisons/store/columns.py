"""How a trial file stores its per-step arrays: float32 columns, byte-shuffled, deflated, some rounded.

A trial file (``DIR/trials/<scenario>/<label>/run-<i>.npz``) is a zip of
deflated members (``numpy.savez_compressed``); each per-step array is stored
as one ``uint8`` member holding its bytes *shuffled* (every value's first
byte, then every second byte, ...), which puts the slowly varying exponent
bytes together and lets deflate shrink them. The metadata's ``"layout"``
records each array's stored dtype, shape and treatment, and reading restores
``float64`` arrays of the original shapes.

Precision (why it is enough: every table number is computed from the float64
arrays before they are written and stored in the metadata; the per-step arrays
only feed figures):

* ``times`` and ``true_poses`` stay float64 (exact: the truth is the recording's, bit for bit).
* ``means``, particle weights and diagnostics are float32: relative error
  <= 2**-24 (0.1 micrometre at 2 m; integer counters below 2**24 exact).
* ``covs`` (only the upper triangle of each symmetric 3 x 3 is stored), the step
  timings and the particle snapshots' poses are float32 rounded to nearest with
  11 significant bits: relative error <= 2**-11 = 4.9e-4 (1 mm at 2 m for a
  particle, 0.05 % of a variance or a step cost).

A file without ``"layout"`` (written by earlier versions, plain float64
members) is read as it is.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Arrays rounded to :data:`ROUNDED_BITS` significant bits (see the module's precision list).
ROUNDED = ("covs", "predict_wall", "predict_cpu", "update_wall", "update_cpu", "snapshot_poses")
#: Significant bits kept in :data:`ROUNDED` arrays (of float32's 24).
ROUNDED_BITS = 11
#: Arrays kept as they are.
EXACT = ("times", "true_poses", "snapshot_steps")
_UPPER = np.triu_indices(3)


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


def encode(name: str, values: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
    """``(shuffled bytes, layout entry)`` of one per-step array named ``name``."""
    array = np.asarray(values)
    entry: dict[str, Any] = {"dtype": str(array.dtype), "shape": list(array.shape), "packed": False}
    if name == "covs" and array.ndim == 3 and array.shape[1:] == (3, 3):
        array = array[:, _UPPER[0], _UPPER[1]]
        entry["packed"] = True
    if array.dtype.kind == "f" and name not in EXACT:
        array = _round(array, ROUNDED_BITS) if name in ROUNDED else array.astype(np.float32)
    entry["stored"] = str(array.dtype)
    entry["stored_shape"] = list(array.shape)
    return _shuffle(array), entry


def decode(data: np.ndarray, entry: dict[str, Any]) -> np.ndarray:
    """The array :func:`encode` stored as ``data`` with ``entry``, in its original dtype and shape.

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
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"layout entry {entry!r} is malformed ({error})") from None
    if stored.kind not in "fiub" or dtype.kind not in "fiub":
        raise ValueError(f"layout entry {entry!r} names a dtype that is not numeric")
    array = _unshuffle(np.asarray(data), stored, stored_shape).astype(dtype)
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
