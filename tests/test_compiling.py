"""The compile clock: it counts numba's compilations once each, and a worker's only when it ran elsewhere."""

from __future__ import annotations

import os

import numba
import numpy as np

from filter_zoo.world.compiling import COMPILE_CLOCK, CompileClock, measured_call


def _fresh_kernel():
    @numba.njit(cache=False)
    def inner(x):
        return x + 1.0

    @numba.njit(cache=False)
    def outer(values):
        total = 0.0
        for value in values:
            total += inner(value)
        return total

    return outer


def test_a_compilation_is_counted_once_with_its_callees_and_a_second_call_is_free():
    kernel = _fresh_kernel()
    seconds, kernels = COMPILE_CLOCK.mark()
    assert kernel(np.arange(3.0)) == 6.0
    after_seconds, after_kernels = COMPILE_CLOCK.mark()
    # outer's compilation compiles inner inside it: one outermost event.
    assert after_kernels - kernels == 1
    assert after_seconds > seconds
    kernel(np.arange(4.0))
    assert COMPILE_CLOCK.mark() == (after_seconds, after_kernels)


def test_measured_call_reports_the_compilations_of_its_call():
    value, seconds, kernels, pid = measured_call(_fresh_kernel(), np.ones(2))
    assert (value, kernels, pid) == (4.0, 1, os.getpid())
    assert seconds > 0.0


def test_remote_reports_are_added_only_from_another_process():
    clock = CompileClock()
    clock.add_remote(2.5, 3, os.getpid())
    assert clock.total() == (0.0, 0)
    assert clock.line() == "numba compiled nothing (every kernel came from its on-disk cache)"
    clock.add_remote(2.5, 3, os.getpid() + 1)
    assert clock.total() == (2.5, 3)
    assert clock.line().startswith("numba compiled 3 kernel(s) in 2.5 s of CPU")


def test_each_kernel_is_named_with_its_compile_time():
    kernel = _fresh_kernel()
    kernel(np.ones(1))
    name = f"{__name__}._fresh_kernel.<locals>.outer"
    assert COMPILE_CLOCK.by_kernel[name] > 0.0
    assert f"{__name__}._fresh_kernel.<locals>.inner" not in COMPILE_CLOCK.by_kernel  # counted inside outer


def test_recordings_and_arenas_sent_to_a_worker_keep_their_arrays_read_only():
    """numba compiles a kernel again for writable inputs: what a worker unpickles must match its parent's arrays."""
    import dataclasses
    import pickle

    from filter_zoo.comparisons.scenarios import get_scenario

    scenario = dataclasses.replace(get_scenario("tracking").with_duration(0.3), ray_caster="analytic")
    recording = scenario.simulate(3)
    arena = scenario.arena
    assert not arena.kernel_geometry[0].flags.writeable  # cached in the parent, read-only
    received, received_arena = pickle.loads(pickle.dumps((recording, arena)))
    assert not any(getattr(received, name).flags.writeable for name in ("times", "poses", "ranges", "odometry"))
    assert not any(array.flags.writeable for array in received_arena.kernel_geometry)
    np.testing.assert_array_equal(received.ranges, recording.ranges)
    assert received_arena == arena
