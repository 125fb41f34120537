"""The write lock of a results directory, and the check that files can be created in it.

The lock is ``fcntl.flock`` on ``DIR/.lock``, a file holding the holder's pid
and host. The kernel releases it when its holder dies, however it dies, so a
lock left by a dead process is simply taken over. A ``flock`` belongs to the
open file, which a forked child (a sweep's worker) shares; so children drop
their copy at once (:func:`os.register_at_fork`), or a killed sweep's lock
would outlive it until its last worker had exited.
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
#: Descriptors of the locks this process holds: a forked child closes them (see the module docstring).
_HELD: set[int] = set()


def _close_held_in_child() -> None:
    # Point each descriptor at /dev/null rather than closing it: the child's copy of the lock's file
    # object still owns the number and closes it at exit, which must not hit a file the child opened since.
    if not _HELD:
        return
    null = os.open(os.devnull, os.O_RDWR)
    try:
        for descriptor in _HELD:
            with contextlib.suppress(OSError):
                os.dup2(null, descriptor)
    finally:
        os.close(null)
    _HELD.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_held_in_child)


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
        _HELD.add(handle.fileno())
        yield
    finally:
        _HELD.discard(handle.fileno())
        handle.close()


def check_writable(directory: Path) -> None:
    """Raise ``ValueError`` naming ``directory`` unless files can be created in it (creating it if missing)."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".write-test-"):
            pass
    except OSError as error:
        raise ValueError(f"output directory {str(directory)!r} is not writable: {error.strerror or error}") from None
