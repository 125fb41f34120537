"""Where a sweep's work runs: in this process, on a process pool, or on a Dask cluster.

:func:`make_executor` returns a ``concurrent.futures`` executor and how to
close it: :class:`SerialExecutor` for ``workers=1``, a ``ProcessPoolExecutor``
for more (workers started with :func:`start_method`, each made to die with
the sweep by :func:`~filter_zoo.comparisons.sweeps.workers.die_with_parent`), or a
Dask cluster's executor for ``scheduler="tcp://host:port"``. The sweep's
process keeps every file write to itself, so results never depend on which
executor ran them.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

from filter_zoo.comparisons.sweeps.workers import die_with_parent

__all__ = [
    "WORKERS_PER_CORE",
    "SerialExecutor",
    "make_executor",
    "sigterm_as_interrupt",
    "start_method",
    "stop_workers",
    "worker_count",
]

#: Most local worker processes per core: more only take turns on the same cores, each holding its own memory.
WORKERS_PER_CORE = 4


class SerialExecutor(Executor):
    """Runs each submitted call at once in this process (``workers=1``; easiest to debug)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # noqa: BLE001 - handed to the caller through the future
            future.set_exception(error)
        return future


def worker_count(workers: int | None = None, tasks: int | None = None) -> int:
    """How many local worker processes to start: ``workers`` (default one per core), capped.

    At most :data:`WORKERS_PER_CORE` per core, and never more than ``tasks``
    (the most that can run at once), so ``--workers 1000`` for one trial
    runs it in this process.

    Raises
    ------
    ValueError
        ``workers`` below 1.
    """
    cores = os.cpu_count() or 1
    count = cores if workers is None else int(workers)
    if count < 1:
        raise ValueError(f"workers must be >= 1, got {count}")
    count = min(count, WORKERS_PER_CORE * cores)
    return count if tasks is None else max(1, min(count, int(tasks)))


def make_executor(
    workers: int | None = None, scheduler: str | None = None, tasks: int | None = None
) -> tuple[Executor, Callable[[], None]]:
    """The executor a sweep runs on (see the module docstring) and how to close it.

    ``tasks``, when known, caps the local processes (:func:`worker_count`).
    """
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise ValueError("--scheduler needs Dask: pip install 'filter-zoo[dask]'") from None
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as error:
            raise ValueError(f"cannot connect to the Dask scheduler at {scheduler!r}: {error}") from None
        executor = client.get_executor()

        def close_client() -> None:
            executor.shutdown(wait=True)
            client.close()

        return executor, close_client
    workers = worker_count(workers, tasks)
    if workers == 1:
        serial = SerialExecutor()
        return serial, lambda: serial.shutdown(wait=True, cancel_futures=True)
    method = start_method()
    pool = ProcessPoolExecutor(
        workers, mp_context=get_context(method), initializer=die_with_parent, initargs=(os.getpid(),)
    )
    if method == "fork":
        # A fork pool starts all its workers at the first submit, before its own manager thread: do it now,
        # while this process still runs a single thread (a progress bar starts a monitor thread later).
        pool.submit(int).result()
    return pool, lambda: pool.shutdown(wait=True, cancel_futures=True)


def start_method() -> str:
    """How process-pool workers start: ``fork`` where it is safe, else ``spawn``.

    A forked worker is ready at once, with every module and compiled kernel
    this process has loaded; a spawned one first re-imports the package and
    reloads its kernels from numba's cache (about 1.6 s of CPU per worker, the
    bench's ``sweep_scaling`` case shows it), which on a short sweep costs
    more than the second worker gains. Forking is unsafe when another thread
    may hold a lock at that moment (Dask's, a user's), so ``fork`` is used
    only on Linux and only while this process runs a single Python thread.
    Results do not depend on it: workers get their inputs and seeds from the
    tasks, never from inherited state.
    """
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Inside the block, ``SIGTERM`` raises ``KeyboardInterrupt``: the sweep stops as on Ctrl-C, resumably."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def stop_workers(executor: Executor) -> None:
    """End a process pool's workers now, without waiting for their tasks."""
    # On an interrupt the trials in flight are abandoned (they are redone on resume), so the
    # workers are ended now rather than waited for; shutdown then finds them gone.
    processes = getattr(executor, "_processes", None) or {}
    for process in list(processes.values()):
        if process.is_alive():
            process.terminate()
