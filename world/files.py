"""Crash-safe file writing shared by recordings, the results store and the report."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], None]) -> Path:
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
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path
