"""What a sweep's worker processes run: simulations, trials, their seeds, and dying with the sweep.

Kept apart from :mod:`filter_zoo.comparisons.sweeps.runner` so that a spawned worker
imports only what a trial needs (not the results store, pandas or the
progress bar): a worker unpickles these functions by their module.
The seeds are described in the runner's docstring.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import os
import signal
import sys
import threading
import time
import traceback
from typing import Any

import numpy as np

from filter_zoo.comparisons.measures.bound import BoundShare, bound_share
from filter_zoo.comparisons.scenarios import Scenario
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, TrialResult, failed_trial, run_trial
from filter_zoo.world.recording import Recording

WORLD_STREAM = 0
ESTIMATOR_STREAM = 1
_PR_SET_PDEATHSIG = 1
#: What computing a bound raises when its numbers go bad.
BOUND_ERRORS = (FloatingPointError, OverflowError, np.linalg.LinAlgError)


def stable_key(name: str) -> int:
    """A 32-bit spawn-key word from a name: the first four bytes of its SHA-256, big-endian."""
    return int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:4], "big")


def world_seed(root_seed: int, scenario: str, run: int) -> np.random.SeedSequence:
    """The stream that simulates run ``run`` of ``scenario``."""
    return np.random.SeedSequence(root_seed, spawn_key=(WORLD_STREAM, stable_key(scenario), int(run)))


def estimator_seed(root_seed: int, scenario: str, run: int, label: str) -> np.random.SeedSequence:
    """The stream of estimator ``label`` on run ``run`` of ``scenario``."""
    return np.random.SeedSequence(
        root_seed, spawn_key=(ESTIMATOR_STREAM, stable_key(scenario), int(run), stable_key(label))
    )


def simulate_task(
    scenario: Scenario, run: int, root_seed: int
) -> tuple[str, Recording | str] | tuple[str, Recording, BoundShare | None]:
    """Simulate one run: ``("ok", recording, bound share)`` or ``("failed", traceback)``.

    The recording's ``extra["sweep"]`` is stamped with ``root_seed``, the
    scenario's name and ``run``, which the results store checks on every read.

    The bound share is the recording's ``J_k^-1`` and its regularity check
    (:func:`~filter_zoo.comparisons.measures.bound.bound_share`, for the
    scenario's prior), computed here so that the bound at the end of a sweep
    is a sum; ``None`` if it overflows or is singular (the sweep then finds
    and reports that when it computes the bound).
    """
    try:
        recording = scenario.simulate(world_seed(root_seed, scenario.recordings_key, run))
    except Exception:  # noqa: BLE001 - recorded as a failure of every trial of this run
        return "failed", traceback.format_exc()
    # The sweep's identity travels in the file, so a recording copied from another run or sweep is recognised.
    stamp = {"root_seed": int(root_seed), "scenario": scenario.name, "run": int(run)}
    recording = dataclasses.replace(recording, extra={**recording.extra, "sweep": stamp})
    share: BoundShare | None = None
    if recording.has_truth:  # a log without ground truth has no bound
        try:
            with np.errstate(over="raise", invalid="raise", divide="raise"):
                share = bound_share(recording, scenario.prior(recording))
        except (*BOUND_ERRORS, ValueError):  # ValueError: no range derivatives on this map (a grid)
            share = None
    return "ok", recording, share


def trial_task(
    scenario: Scenario, estimator: EstimatorConfig, recording: Recording, run: int, root_seed: int
) -> TrialResult:
    """Run one trial; an exception becomes a ``status="failed"`` result with its traceback."""
    seed = estimator_seed(root_seed, scenario.name, run, estimator.label)
    info = {"spawn_key": list(seed.spawn_key), "root_seed": root_seed, "tags": estimator_tags(estimator.name)}
    try:
        return run_trial(scenario, estimator, recording, seed, run, info)
    except Exception as error:  # noqa: BLE001 - a failing estimator must not stop the sweep
        return failed_trial(scenario.name, estimator.label, run, error, {"estimator": estimator.name, **info})


def estimator_tags(name: str) -> dict[str, Any]:
    """The tags of estimator ``name`` as a plain dict, stored so a report can group results without importing it.

    ``{}`` when the class cannot be loaded here (its trials then fail with their own message).
    """
    from filter_zoo import estimators

    try:
        return dataclasses.asdict(estimators.get_tags(name))
    except (ImportError, ValueError):
        return {}


def worker_start_up() -> dict[str, float]:
    """What a fresh worker has spent before its first trial (s), for ``filter-zoo bench``.

    ``cpu_before_task`` is this process's CPU time when the task starts (the
    interpreter, the imports the pool's unpickling of its initializer pulled
    in, the initializer); ``compiled_kernels_cpu`` the CPU time of the first
    call of each compiled kernel (numba loading it from its on-disk cache, or
    compiling it if that is missing).
    """
    cpu_before_task = time.process_time()
    from filter_zoo.estimators.gaussian import safety
    from filter_zoo.estimators.particle.resampling import systematic
    from filter_zoo.world.maps.arena import Arena

    start = time.process_time()
    Arena().cast(np.zeros((1, 3)), np.zeros(1), 1.0)
    systematic(np.full(4, 0.25), np.random.default_rng(0))
    safety.check_belief(np.zeros(3), np.eye(3), np.ones(4), np.zeros((0, 3)), 10.0, 3.0)
    passed = np.empty(1, dtype=bool)
    safety.select_beams(np.ones(1), np.ones(1), np.zeros(1, dtype=bool), np.ones(1), 2.0, 3.0, 1.0, passed)
    safety.probe_points(np.zeros(3), np.eye(3), 1.0)
    safety.linearised_moments(np.ones(1), np.zeros((1, 3)), np.eye(3), np.ones(1), np.zeros((1, 1), dtype=np.int64))
    return {"cpu_before_task": cpu_before_task, "compiled_kernels_cpu": time.process_time() - start}


def die_with_parent(parent_pid: int, poll_seconds: float = 0.5) -> None:
    """Worker initializer: make this process exit as soon as ``parent_pid`` dies, however it dies.

    On Linux the kernel sends ``SIGKILL`` on the parent's death
    (``prctl(PR_SET_PDEATHSIG)``). Everywhere, a daemon thread also watches
    the parent pid and exits the process once the worker has been re-parented
    (which a dead parent implies), so a killed sweep never leaves workers
    computing, and holding memory, for nobody.
    """
    # A forked worker inherits the sweep's SIGTERM handler (which turns the signal into KeyboardInterrupt, to
    # stop the sweep resumably): a worker told to stop should just stop, as a spawned one does.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        # The death signal follows the *thread* that started this worker. The pool starts its workers
        # from the thread calling submit (the sweep's main thread, alive as long as the sweep), and the
        # watcher below covers any other case.
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the watcher thread below still ends the worker
    if os.getppid() != parent_pid:
        os._exit(1)  # the parent died before the signal was armed

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_seconds)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
