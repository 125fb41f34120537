"""How much CPU numba spends compiling, in this process and in the workers it reports for.

numba fires a ``numba:compile`` event around every compilation and none when a
kernel is loaded from its on-disk cache (``cache=True``), so the clock here,
installed before the first kernel is compiled, measures exactly the cost a
warm cache removes. Nested compilations (a kernel's callees) are counted once,
in the outermost event. Worker processes measure their own compilations and
their results carry them back (:meth:`CompileClock.add_remote`).
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any

import numpy as np
from numba.core import event


class CompileClock(event.Listener):
    """Accumulates the process CPU time (s) of numba's outermost compilations, and remote workers' reports."""

    def __init__(self) -> None:
        self._local = threading.local()
        self._lock = threading.Lock()
        self.seconds = 0.0
        self.kernels = 0
        self.remote_seconds = 0.0
        self.remote_kernels = 0
        #: Seconds per compiled kernel (``module.name``) in this process, outermost compilations only.
        self.by_kernel: dict[str, float] = {}

    def on_start(self, event: Any) -> None:
        """Start the clock at an outermost compilation (numba nests the compilations of callees)."""
        depth = getattr(self._local, "depth", 0)
        if depth == 0:
            self._local.started = time.process_time()
        self._local.depth = depth + 1

    def on_end(self, event: Any) -> None:
        """Stop the clock at the end of an outermost compilation and book it to its kernel."""
        self._local.depth -= 1
        if self._local.depth == 0:
            seconds = time.process_time() - self._local.started
            function = getattr(event.data.get("dispatcher"), "py_func", None) if isinstance(event.data, dict) else None
            name = f"{function.__module__}.{function.__qualname__}" if function is not None else "?"
            with self._lock:
                self.seconds += seconds
                self.kernels += 1
                self.by_kernel[name] = self.by_kernel.get(name, 0.0) + seconds

    def mark(self) -> tuple[float, int]:
        """``(seconds, kernels)`` compiled in this process so far, to subtract from a later :meth:`mark`."""
        return self.seconds, self.kernels

    def add_remote(self, seconds: float, kernels: int, pid: int) -> None:
        """Count a worker's compilations, unless ``pid`` is this process (then they are counted already)."""
        if pid != os.getpid():
            with self._lock:
                self.remote_seconds += seconds
                self.remote_kernels += kernels

    def total(self) -> tuple[float, int]:
        """``(seconds, kernels)`` compiled here and in the workers that reported."""
        return self.seconds + self.remote_seconds, self.kernels + self.remote_kernels

    def line(self) -> str:
        """One line for the CLI: the CPU spent compiling (0 when every kernel came from numba's cache)."""
        seconds, kernels = self.total()
        if kernels == 0:
            return "numba compiled nothing (every kernel came from its on-disk cache)"
        return (
            f"numba compiled {kernels} kernel(s) in {seconds:.1f} s of CPU (cached on disk: the next run compiles none)"
        )


#: The process's clock, registered with numba when this module is first imported.
COMPILE_CLOCK = CompileClock()
event.register("numba:compile", COMPILE_CLOCK)


def measured_call(function: Any, *args: Any) -> tuple[Any, float, int, int]:
    """``(function(*args), compile seconds, kernels compiled, pid)``: a worker task that reports its compilations."""
    seconds, kernels = COMPILE_CLOCK.mark()
    value = function(*args)
    after_seconds, after_kernels = COMPILE_CLOCK.mark()
    return value, after_seconds - seconds, after_kernels - kernels, os.getpid()


def read_only(array: np.ndarray) -> np.ndarray:
    """``array`` as a read-only view (itself if it is one already), to pass to a compiled kernel.

    numba compiles a kernel once per argument type, and an array's writability
    is part of its type: when some callers pass read-only arrays (an estimator's
    readings, a recording's rows) and others writable ones (a copy, a fancy-indexed
    subset), every kernel is compiled twice. Inputs made read-only here are one type.
    """
    if not array.flags.writeable:
        return array
    view = array.view()
    view.flags.writeable = False
    return view
