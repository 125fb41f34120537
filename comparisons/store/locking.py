"""The write lock of a results directory, and the check that files can be created in it.

The lock is ``fcntl.flock`` on ``DIR/.lock``, a file holding the holder's pid
and host. The kernel releases it when its holder dies, however it dies, so a
lock left by a dead process is simply taken over.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

#: The write lock of a results directory (see :meth:`~filter_zoo.comparisons.store.ResultsStore.lock`).
LOCK_NAME = ".lock"


@contextlib.contextmanager
def hold_lock(directory: Path) -> Iterator[None]:
    """Hold ``directory``'s write lock (``directory/.lock``) for the ``with`` block.

    Raises
    ------
    ValueError
        Another live process holds the lock; the message names it.
    """
    directory.mkdir(parents=True, exist_ok=True)
    handle = open(directory / LOCK_NAME, "a+b")  # noqa: SIM115 - held for the whole with-block
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read(200).decode("utf-8", "replace").strip() or "an unknown process"
            raise ValueError(
                f"{str(directory)!r} is being written by another sweep ({holder}); "
                "wait for it to finish or use another output directory"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()} on host {socket.gethostname()}\n".encode())
        handle.flush()
        yield
    finally:
        handle.close()


def check_writable(directory: Path) -> None:
    """Raise ``ValueError`` naming ``directory`` unless files can be created in it (creating it if missing)."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".write-test-"):
            pass
    except OSError as error:
        raise ValueError(f"output directory {str(directory)!r} is not writable: {error.strerror or error}") from None
