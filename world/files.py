"""Crash-safe file writing and size-capped ``.npz`` reading, shared by recordings, the results store and the report."""

from __future__ import annotations

import os
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> Path:
    """Call ``write(stream)`` on a temporary file beside ``path``, then move it into place.

    A reader, or a process killed half way, sees either the old file or the
    complete new one, never a partial file: the data is flushed and synced
    before ``os.replace``, which is atomic within a folder. The temporary file
    is removed on any failure. The result gets the ordinary permissions of a
    new file (``0o666`` less the umask) rather than ``mkstemp``'s private ``0o600``.

    Parameters
    ----------
    path : path-like
        Destination; missing parent folders are created.
    write : callable
        Receives a binary stream.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OSError
        As the system raised it, naming ``path`` when it named no file (a full
        disk's ``ENOSPC`` names none).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, path)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        if error.filename is None:
            raise naming(error, path) from None
        raise
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def naming(error: OSError, path: str | os.PathLike) -> OSError:
    """``error`` (same type and ``errno``) naming ``path``: ``[Errno 28] No space left on device: 'path'``."""
    return type(error)(error.errno, error.strerror or str(error), os.fspath(path))


#: Default cap (bytes) on what :func:`open_npz` lets a file's arrays unpack to: far above any
#: recording or trial a sweep writes (the built-in 60 s runs: 68 kB recordings, 156-199 kB trials), far
#: below a machine's memory.
MAX_NPZ_BYTES = 1 << 30

#: What a damaged or hostile ``.npz`` raises from ``numpy.load`` and its members.
NPZ_ERRORS = (
    OSError,
    EOFError,
    ValueError,
    KeyError,
    TypeError,
    AttributeError,
    RecursionError,
    MemoryError,
    UnicodeDecodeError,
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    NotImplementedError,
    RuntimeError,
)


def npz_array_sizes(path: str | os.PathLike) -> dict[str, int]:
    """Bytes each array of an ``.npz`` file would take once read, from the ``.npy`` headers alone.

    Nothing beyond each member's header is decompressed, so a small file whose
    header announces a huge array is caught before any memory is allocated.

    Returns
    -------
    dict of str to int
        Array name (without ``.npy``) to ``prod(shape) * itemsize``.

    Raises
    ------
    ValueError
        A member that is not an ``.npy`` array, or an object (pickle) array.
    """
    sizes: dict[str, int] = {}
    with zipfile.ZipFile(path) as archive:
        for member in archive.infolist():
            name = member.filename[:-4] if member.filename.endswith(".npy") else member.filename
            with archive.open(member) as stream:
                version = np.lib.format.read_magic(stream)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(stream)
                elif version == (2, 0):
                    shape, _, dtype = np.lib.format.read_array_header_2_0(stream)
                else:
                    raise ValueError(f"array {name!r} has unsupported .npy version {version}")
            if dtype.hasobject:
                raise ValueError(f"array {name!r} holds Python objects (pickled data), which are never loaded")
            sizes[name] = int(np.prod(shape, dtype=object)) * dtype.itemsize
    return sizes


def open_npz(path: str | os.PathLike, max_bytes: int = MAX_NPZ_BYTES) -> np.lib.npyio.NpzFile:
    """``numpy.load(path, allow_pickle=False)`` after checking the announced sizes against ``max_bytes``.

    Raises
    ------
    ValueError
        The arrays together would exceed ``max_bytes`` (naming the largest), or a header is bad.
    Exception
        One of :data:`NPZ_ERRORS` for a file that is not a readable ``.npz``; callers wrap it
        in one message naming the file.
    """
    sizes = npz_array_sizes(path)
    total = sum(sizes.values())
    if total > max_bytes:
        largest = max(sizes, key=sizes.__getitem__)
        raise ValueError(
            f"arrays would take {total} bytes (array {largest!r}: {sizes[largest]}), above the cap of {max_bytes}; "
            "pass a larger max_bytes if the file is trusted"
        )
    return np.load(path, allow_pickle=False)


def describe_error(error: BaseException) -> str:
    """One line saying what went wrong reading a file (for messages that also name the file)."""
    if isinstance(error, KeyError) and error.args:
        text = str(error.args[0])
        suffix = " is not a file in the archive"
        return f"missing array {text[: -len(suffix)]!r}" if text.endswith(suffix) else f"missing key {text!r}"
    return " ".join(str(error).split()) or type(error).__name__
