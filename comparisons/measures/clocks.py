"""Two clocks for timing code: wall time and this process's CPU time, read together."""

from __future__ import annotations

import statistics
import time
from typing import NamedTuple


class Timing(NamedTuple):
    """One figure on two clocks (s): wall time (:func:`time.perf_counter`) and this process's CPU time.

    The wall time is the benchmark's figure. The CPU time
    (:func:`time.process_time`, all threads of the process) leaves out the
    time the process waited for a core, so on a machine busy with other work
    it stays close to what the wall time would be on an idle one.
    """

    wall: float
    cpu: float


def now() -> Timing:
    """Both clocks' current readings."""
    return Timing(time.perf_counter(), time.process_time())


def elapsed(start: Timing, end: Timing) -> Timing:
    """``end - start`` on both clocks."""
    return Timing(end.wall - start.wall, end.cpu - start.cpu)


def median(samples: list[Timing]) -> Timing:
    """The median of each clock over ``samples``."""
    return Timing(statistics.median(t.wall for t in samples), statistics.median(t.cpu for t in samples))
