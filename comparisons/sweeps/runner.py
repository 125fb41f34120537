"""Monte Carlo sweeps over scenarios x estimators x runs, resumable and parallel.

Seeds. Every stream is a ``numpy.random.SeedSequence(root_seed, spawn_key=...)``,
exactly what ``SeedSequence(root_seed).spawn`` builds, but with spawn keys
made from stable names instead of list positions:

* the world of scenario ``s``, run ``i``: ``(0, key(s), i)`` (``s`` is the
  scenario's ``world`` if set, so paired scenarios share recordings);
* estimator ``e`` on that recording: ``(1, key(s), i, key(label of e))``,

where ``key(name)`` is the first four bytes of the SHA-256 of the UTF-8 name,
big-endian. Adding, removing or reordering estimators or scenarios therefore
changes no other stream, and every estimator of a run sees the same recording
(simulated once, stored, and loaded back from its file before any estimator
runs on it). The root seed and the keys are stored in ``sweep.json``.

Execution (:mod:`filter_zoo.comparisons.sweeps.executors`). Work goes to a ``concurrent.futures`` executor: in-process
(``workers=1``), a ``ProcessPoolExecutor`` (``workers`` processes, default
``os.cpu_count()``; see :func:`start_method` for ``fork`` or ``spawn``), or a
Dask cluster (``scheduler="tcp://host:port"``, through
``dask.distributed.Client(address).get_executor()``; install
``filter-zoo[dask]``). Workers only compute; the main process writes every
file, atomically, as each result arrives, so a shared file system is not
needed and a sweep killed at any moment loses only the trials in flight.
Results do not depend on the executor: the same root seed gives bit-identical
estimates serially, on processes or on Dask (timings of course differ).

Passes (:func:`run_passes`). A sweep may be several :class:`SweepPass` es (the
report's main, frontier and world passes, or a sequential look's scenarios),
submitted together: a scenario in two passes is simulated once per run, and
recordings go to the workers in decreasing order of :func:`expected_work`, so
no pass waits for the last trial of another and the longest trials do not
start last. The order changes no result.

Workers die with their parent: each process-pool worker asks the kernel for
``SIGKILL`` when the sweep dies (``prctl(PR_SET_PDEATHSIG)`` on Linux) and
watches its parent pid as the portable fallback, so killing a sweep, even
with ``SIGKILL``, leaves no worker (and so no resource tracker) behind.
``SIGTERM`` stops a sweep as Ctrl-C does: trials in flight are abandoned, the
finished ones kept, and the same command resumes.

Checks before any trial: :func:`check_scenario` (fixed start and kidnap poses
valid, at most :data:`~filter_zoo.world.simulation.MAX_STEPS` steps, commands
that do not overflow), ``runs`` at most :data:`MAX_RUNS`, each estimator built
and reset once; the directory's write lock (:meth:`ResultsStore.lock`) is then
taken, so a second sweep on it is refused before it touches any file.

Resuming. Unreadable trial or recording files, and recordings holding
another run than their name says, are moved to ``quarantine/`` and redone.
Trials whose file exists (ok or failed) are skipped; ``retry_failed=True``
runs failed ones again. Re-running into a directory made with a different
root seed (recorded in ``sweep.json`` and in every trial and recording file,
so a lost ``sweep.json`` does not let seeds mix), or with a different
definition under the same scenario name, is refused (``ValueError``) rather
than mixing results.
Estimators are keyed by their canonical spec (defaults filled in, parameters
sorted), so ``ekf`` and ``ekf:truncate=True`` are one estimator. The bound of
each scenario is recomputed over exactly the recordings of the runs with
stored trials: the worker that simulates a recording also computes its share
of the bound (``J_k^-1`` and its regularity check), so the end of a sweep only sums shares (and
computes those of recordings simulated by an earlier sweep).

The workers run the functions of :mod:`filter_zoo.comparisons.sweeps.workers`
(simulation, trial, seeds, the parent-death initializer), a module that does
not import the store, pandas or the progress bar, so a spawned worker starts
with only what a trial needs.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.comparisons.measures.bound import BoundShare, average_bound, bound_share
from filter_zoo.comparisons.measures.regularity import combine
from filter_zoo.comparisons.scenarios import Scenario
from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.comparisons.sweeps.executors import (
    make_executor,
    sigterm_as_interrupt,
    stop_workers,
    worker_count,
)
from filter_zoo.comparisons.sweeps.progress import ProgressBar
from filter_zoo.comparisons.sweeps.request import (
    Sweep,
    SweepPass,
    checked_sweep,
    merged_config,
)
from filter_zoo.comparisons.sweeps.trials import WARM_UP_STEPS, EstimatorConfig, failed_trial, is_warm, warm_up
from filter_zoo.comparisons.sweeps.workers import (
    BOUND_ERRORS,
    simulate_task,
    trial_task,
)
from filter_zoo.world.compiling import COMPILE_CLOCK, measured_call
from filter_zoo.world.recording import Recording

PROGRAM = "filter-zoo"
#: Re-exported from :mod:`filter_zoo.comparisons.sweeps.workers`, where the workers' functions live.


# ---------------------------------------------------------------- the sweep
def compile_before_workers(pairs: Iterable[tuple[Scenario, EstimatorConfig]], root_seed: int) -> None:
    """Compile, in this process, every kernel the trials of ``pairs`` will call, before any worker starts.

    Each scenario is simulated over a few steps (its bound share too) and
    each of its estimators warmed up on that recording
    (:func:`~filter_zoo.comparisons.sweeps.trials.warm_up`). Forked workers then
    inherit the compiled kernels and Dask's processes load them from numba's
    on-disk cache: the kernels are compiled once, not once per worker. Pairs
    already warm in this process are skipped, so later sweeps of a report pay nothing.
    """
    todo: dict[str, tuple[Scenario, dict[str, EstimatorConfig]]] = {}
    for scenario, estimator in pairs:
        if not is_warm(scenario, estimator):
            todo.setdefault(scenario.name, (scenario, {}))[1][estimator.spec] = estimator
    for scenario, estimators in todo.values():
        short = scenario.with_duration((WARM_UP_STEPS + 2) * scenario.dt)
        status, recording, *_ = simulate_task(short, 0, root_seed)
        if status != "ok" or not isinstance(recording, Recording):
            continue  # the real runs will fail the same way and say why
        for estimator in estimators.values():
            try:
                warm_up(scenario, estimator, recording)
            except Exception:  # the real trial reports the failure, with its traceback
                continue


def run_sweep(
    scenarios: Sequence[Scenario],
    estimators: Sequence[EstimatorConfig],
    runs: int,
    root_seed: int,
    out: str | os.PathLike,
    **options: Any,
) -> ResultsStore:
    """Run every missing trial of ``scenarios x estimators x range(runs)`` into ``out``.

    One :class:`SweepPass` of :func:`run_passes`, which documents ``options``.

    Parameters
    ----------
    scenarios : sequence of Scenario
    estimators : sequence of EstimatorConfig
        Labels must be distinct.
    runs : int
        Runs per scenario (>= 1).
    root_seed : int
        The root of every stream (>= 0).
    out : path
        The results directory (:class:`~filter_zoo.comparisons.store.ResultsStore`).

    Returns
    -------
    ResultsStore
        With ``summary.csv`` and the bounds regenerated.
    """
    return run_passes([SweepPass(scenarios, estimators, runs)], root_seed, out, **options)


def run_passes(
    passes: Sequence[SweepPass],
    root_seed: int,
    out: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: Executor | None = None,
    progress: bool | None = None,
    command: Sequence[str] | None = None,
    retry_failed: bool = False,
) -> ResultsStore:
    """Run every missing trial of every pass into ``out``, all passes' work on the workers at once.

    A scenario in several passes is simulated once per run, for all of their
    estimators. Recordings are simulated in decreasing order of the work they
    bring (steps x beams x trials, :func:`expected_work`), so the longest
    trials do not start last while the other workers idle.

    Parameters
    ----------
    passes : sequence of SweepPass
        Checked by :func:`~filter_zoo.comparisons.sweeps.request.checked_sweep` before any work.
    root_seed : int
        The root of every stream (>= 0).
    out : path
        The results directory (:class:`~filter_zoo.comparisons.store.ResultsStore`).
    workers : int, optional
        Local processes (default ``os.cpu_count()``; 1 runs in this process), at most
        :data:`~filter_zoo.comparisons.sweeps.executors.WORKERS_PER_CORE` per core and
        never more than the trials to run.
    scheduler : str, optional
        A Dask scheduler address; overrides ``workers``.
    executor : concurrent.futures.Executor, optional
        Use this one (not shut down afterwards); overrides both.
    progress : bool or None
        Progress bar; ``None`` shows it only on a terminal.
    command : sequence of str, optional
        The command line to record (default ``sys.argv``).
    retry_failed : bool
        Run trials stored as failed again.

    Returns
    -------
    ResultsStore
        With ``summary.csv`` and the bounds regenerated.
    """
    sweep = checked_sweep(passes, root_seed, command)
    store = ResultsStore(out)
    store.check_writable()
    with store.lock(), sigterm_as_interrupt():
        _run_locked(store, sweep, retry_failed, executor, workers, scheduler, progress)
    return store


def expected_work(scenario: Scenario, trials: int) -> float:
    """What simulating one recording of ``scenario`` and running ``trials`` trials on it roughly costs.

    Steps x beams x (1 + trials): the simulator casts every beam at every
    step, and an estimator's step grows with the beams it reads. Only the
    order of the sweep's work depends on it, never a result.
    """
    return scenario.duration / scenario.dt * scenario.rangefinder.beam_count * (1 + trials)


def _run_locked(
    store: ResultsStore,
    sweep: Sweep,
    retry_failed: bool,
    executor: Executor | None,
    workers: int | None,
    scheduler: str | None,
    progress: bool | None,
) -> None:
    root_seed = sweep.root_seed
    config = merged_config(store, sweep)  # refuses the seed or definitions sweep.json records otherwise
    store.check_identity(root_seed)  # ... and files of another seed, should sweep.json be gone
    store.write_config(config)
    # Only the lock holder gets here, so these temporaries are a dead sweep's, never a live one's.
    _remove_stale_temporaries(store.path)
    for line in store.quarantine_damaged():
        print(f"{PROGRAM}: warning: {line}", file=sys.stderr)
    store.migrate_legacy_names()

    done = store.finished()
    if retry_failed:
        done = {key for key in done if store.trial_meta(*key)["status"] == "ok"}
    # (scenario, run) -> its estimators still to run, by label (two passes may share a scenario).
    wanted: dict[tuple[str, int], dict[str, EstimatorConfig]] = {}
    stored_runs = {(name, run) for name, _, run in store.finished()}
    for sweep_pass in sweep.passes:
        for scenario in sweep_pass.scenarios:
            for run in range(sweep_pass.runs):
                todo = {e.label: e for e in sweep_pass.estimators if (scenario.name, e.label, run) not in done}
                if todo:
                    wanted.setdefault((scenario.name, run), {}).update(todo)
                elif (scenario.name, run) in stored_runs and not store.has_recording(scenario.name, run):
                    # Its trials are kept but its recording was quarantined: simulate it again (same seed, same
                    # bytes) so the bound still covers every run the trials cover.
                    wanted.setdefault((scenario.name, run), {})
    by_name = {scenario.name: scenario for scenario in sweep.scenarios}
    # Most work first; ties keep the passes' order (sorted is stable).
    order = sorted(wanted, key=lambda key: -expected_work(by_name[key[0]], len(wanted[key])))
    pending = {key: list(wanted[key].values()) for key in order}
    total = sum(len(todo) for todo in pending.values())

    def close() -> None:
        return None

    own_pool = executor is None
    if executor is None:
        tasks = max(total, len(pending))
        if scheduler is not None or worker_count(workers, tasks) > 1:
            compile_before_workers(
                ((by_name[name], estimator) for (name, _), todo in pending.items() for estimator in todo), root_seed
            )
        # No more processes than can have work at once (a recording re-simulated for its kept trials is a task too).
        executor, close = make_executor(workers, scheduler, tasks=tasks)
    futures: dict[Future, tuple[str, str, int]] = {}
    # Each new recording's share of its scenario's bound, computed by the worker that simulated it.
    shares: dict[tuple[str, int], tuple[np.ndarray, BoundShare | None]] = {}
    try:
        with ProgressBar(
            total=total, desc="trials", unit="trial", disable=None if progress is None else not progress
        ) as bar:

            def submit_trials(name: str, run: int, recording: Recording) -> None:
                for estimator in pending[(name, run)]:
                    future = executor.submit(
                        measured_call, trial_task, by_name[name], estimator, recording, run, root_seed
                    )
                    futures[future] = ("trial", name, run)

            for name, run in pending:
                if store.has_recording(name, run):
                    submit_trials(name, run, store.recording(name, run))
                else:
                    futures[executor.submit(measured_call, simulate_task, by_name[name], run, root_seed)] = (
                        "simulate",
                        name,
                        run,
                    )
            while futures:
                finished, _ = wait(list(futures), return_when=FIRST_COMPLETED)
                for future in finished:
                    kind, name, run = futures.pop(future)
                    outcome, seconds, kernels, pid = future.result()
                    COMPILE_CLOCK.add_remote(seconds, kernels, pid)
                    if kind == "simulate":
                        status, value, *share = outcome
                        if status == "ok":
                            store.save_recording(name, run, value)
                            shares[(name, run)] = (value.times, share[0])
                            # Every estimator gets the stored bytes, not the in-memory copy.
                            submit_trials(name, run, store.recording(name, run))
                        else:
                            for estimator in pending[(name, run)]:
                                message = f"simulation failed:\n{value}"
                                info = {"estimator": estimator.name, "root_seed": root_seed}
                                store.save_trial(failed_trial(name, estimator.label, run, message, info))
                                bar.update()
                    else:
                        store.save_trial(outcome)
                        bar.update()
    except BrokenProcessPool:
        raise RuntimeError(
            f"a worker process died (killed, or out of memory); the finished trials are kept in {str(store.path)!r}: "
            "re-run the same command to resume"
        ) from None
    except BaseException:
        for future in futures:
            future.cancel()
        if own_pool:
            stop_workers(executor)
        raise
    finally:
        close()

    for line in update_bounds(store, sweep.scenarios, shares):
        print(f"{PROGRAM}: warning: {line}", file=sys.stderr)
    store.write_summary()


def update_bounds(
    store: ResultsStore,
    scenarios: Iterable[Scenario],
    shares: dict[tuple[str, int], tuple[np.ndarray, BoundShare | None]] | None = None,
) -> list[str]:
    """Recompute each scenario's bound over exactly the recordings its stored trials used.

    Those are the runs with a stored trial (a sweep re-run with fewer
    ``runs`` keeps dividing by the bound of all the trials it tabulates).
    ``shares`` holds, per ``(scenario, run)``, the recording's times and its
    :class:`~filter_zoo.comparisons.measures.bound.BoundShare` as its worker
    computed it (``None`` if that failed); the
    other runs' shares are computed here from their stored recordings. A
    bound that cannot be computed in floating point (overflow, a singular
    information matrix), is not defined on the map (an occupancy grid) or has no
    ground truth to follow (a log) is removed rather than kept stale; the summary then
    shows NaN ratios for that scenario.

    Returns
    -------
    list of str
        One line per scenario whose bound could not be computed.
    """
    shares = {} if shares is None else shares
    problems = []
    finished = store.finished()
    for scenario in scenarios:
        used = sorted({run for name, _, run in finished if name == scenario.name})
        runs = [run for run in used if (scenario.name, run) in shares or store.has_recording(scenario.name, run)]
        if not runs:
            continue
        if store.has_recording(scenario.name, runs[0]) and not store.recording(scenario.name, runs[0]).has_truth:
            store.remove_bound(scenario.name)
            problems.append(f"no Cramer-Rao bound for scenario {scenario.name!r}: its log has no ground truth")
            continue
        try:
            with np.errstate(over="raise", invalid="raise", divide="raise"):
                times: np.ndarray | None = None
                parts: list[BoundShare] = []
                for run in runs:
                    run_times, share = shares.get((scenario.name, run), (None, None))
                    if run_times is None or share is None:
                        # Not simulated in this sweep, or its worker's computation failed: redo it
                        # here, where a failure is reported.
                        recording = store.recording(scenario.name, run)
                        run_times, share = recording.times, bound_share(recording, scenario.prior(recording))
                    times = run_times if times is None else times
                    parts.append(share)
                regularity = combine([part.regularity for part in parts])
                bound = average_bound(np.asarray(times), [part.inverse for part in parts], regularity)
            if not np.isfinite(bound.covariance).all():
                raise FloatingPointError("non-finite covariance")
        except (*BOUND_ERRORS, ValueError) as error:
            store.remove_bound(scenario.name)
            problems.append(f"no Cramer-Rao bound for scenario {scenario.name!r} ({error}); its ratios are NaN")
            continue
        store.save_bound(scenario.name, bound)
    return problems


def _remove_stale_temporaries(path: Path) -> None:
    # Left by a sweep killed mid-write; the real files were never replaced by them.
    for temporary in path.rglob(".*.tmp"):
        temporary.unlink(missing_ok=True)
