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

Execution (:mod:`filter_zoo.comparisons.executors`). Work goes to a ``concurrent.futures`` executor: in-process
(``workers=1``), a ``ProcessPoolExecutor`` (``workers`` processes, default
``os.cpu_count()``; see :func:`start_method` for ``fork`` or ``spawn``), or a
Dask cluster (``scheduler="tcp://host:port"``, through
``dask.distributed.Client(address).get_executor()``; install
``filter-zoo[dask]``). Workers only compute; the main process writes every
file, atomically, as each result arrives, so a shared file system is not
needed and a sweep killed at any moment loses only the trials in flight.
Results do not depend on the executor: the same root seed gives bit-identical
estimates serially, on processes or on Dask (timings of course differ).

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

Resuming. Unreadable trial or recording files are moved to ``quarantine/``
and redone. Trials whose file exists (ok or failed) are skipped;
``retry_failed=True`` runs failed ones again. Re-running into a directory made
with a different root seed, or with a different definition under the same
scenario name, is refused (``ValueError``) rather than mixing results.
Estimators are keyed by their canonical spec (defaults filled in, parameters
sorted), so ``ekf`` and ``ekf:truncate=True`` are one estimator. The bound of
each scenario is recomputed over exactly the recordings of the runs with
stored trials: the worker that simulates a recording also computes its share
of the bound (``J_k^-1``), so the end of a sweep only sums shares (and
computes those of recordings simulated by an earlier sweep).

The workers run the functions of :mod:`filter_zoo.comparisons.workers`
(simulation, trial, seeds, the parent-death initializer), a module that does
not import the store, pandas or the progress bar, so a spawned worker starts
with only what a trial needs.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from collections.abc import Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.comparisons.bound import average_bound, inverse_information
from filter_zoo.comparisons.environment import package_versions
from filter_zoo.comparisons.executors import (
    SerialExecutor,
    make_executor,
    sigterm_as_interrupt,
    start_method,
    stop_workers,
)
from filter_zoo.comparisons.progress import ProgressBar
from filter_zoo.comparisons.scenarios import Scenario
from filter_zoo.comparisons.store import ResultsStore, dumps
from filter_zoo.comparisons.trials import EstimatorConfig, failed_trial
from filter_zoo.comparisons.workers import (
    BOUND_ERRORS,
    ESTIMATOR_STREAM,
    WORLD_STREAM,
    die_with_parent,
    estimator_seed,
    estimator_tags,
    simulate_task,
    stable_key,
    trial_task,
    worker_start_up,
    world_seed,
)
from filter_zoo.world.kinematics import unicycle_jacobians
from filter_zoo.world.recording import Recording
from filter_zoo.world.simulation import MAX_STEPS

#: Most runs per scenario a sweep accepts: each run stores a recording and one trial file per estimator
#: (tens to a few hundred kB each for the built-in 60 s scenarios), so 100 000 runs of one estimator
#: already take tens of GB.
MAX_RUNS = 100_000
PROGRAM = "filter-zoo"
#: Re-exported from :mod:`filter_zoo.comparisons.workers`, where the workers' functions live.
__all__ = [
    "ESTIMATOR_STREAM",
    "MAX_RUNS",
    "WORLD_STREAM",
    "SerialExecutor",
    "check_scenario",
    "die_with_parent",
    "estimator_seed",
    "make_executor",
    "start_method",
    "run_sweep",
    "simulate_task",
    "stable_key",
    "trial_task",
    "update_bounds",
    "world_seed",
    "worker_start_up",
]


# ---------------------------------------------------------------- configuration
@dataclasses.dataclass(frozen=True)
class _Sweep:
    """A checked request of :func:`run_sweep`: what to run, and the command line to record."""

    scenarios: Sequence[Scenario]
    estimators: Sequence[EstimatorConfig]
    runs: int
    root_seed: int
    command: Sequence[str] | None


def _merged_config(store: ResultsStore, sweep: _Sweep) -> dict[str, Any]:
    scenarios, estimators, runs, root_seed, command = (
        sweep.scenarios,
        sweep.estimators,
        sweep.runs,
        sweep.root_seed,
        sweep.command,
    )
    existing = store.config()
    if existing and existing.get("root_seed") != root_seed:
        raise ValueError(
            f"results in {str(store.path)!r} were made with seed {existing.get('root_seed')}, not {root_seed}; "
            "use the same seed or another output directory"
        )
    stored_scenarios = dict(existing.get("scenarios", {}))
    for scenario in scenarios:
        tables = _plain(scenario.to_dict())
        if scenario.name in stored_scenarios and stored_scenarios[scenario.name] != tables:
            raise ValueError(
                f"scenario {scenario.name!r} in {str(store.path)!r} was defined differently; "
                "rename it or use another output directory"
            )
        stored_scenarios[scenario.name] = tables
    stored_estimators = dict(existing.get("estimators", {}))
    for estimator in estimators:
        entry = _plain({**estimator.to_dict(), "tags": estimator_tags(estimator.name)})
        stored = stored_estimators.get(estimator.label)
        if stored is not None and stored.get("spec", stored) != entry["spec"]:
            raise ValueError(f"estimator label {estimator.label!r} in {str(store.path)!r} had other parameters")
        # The first spelling stays on record; another spelling of the same spec is the same estimator.
        # Fields an older record lacks (its tags) are filled in.
        stored_estimators[estimator.label] = {**entry, **(stored or {})}
    return {
        "format": 1,
        "root_seed": root_seed,
        "runs": max(int(runs), int(existing.get("runs", 0))),
        "scenarios": stored_scenarios,
        "estimators": stored_estimators,
        "spawn_keys": {
            "world": [WORLD_STREAM, "key(scenario)", "run"],
            "estimator": [ESTIMATOR_STREAM, "key(scenario)", "run", "key(label)"],
            "key": "first 4 bytes of sha256(name.encode('utf-8')), big-endian",
            "scenario_keys": {name: stable_key(name) for name in stored_scenarios},
            "estimator_keys": {label: stable_key(label) for label in stored_estimators},
        },
        "command": list(command) if command is not None else list(sys.argv),
        "versions": package_versions(),
    }


def _plain(data: Any) -> Any:
    """What JSON would give back (so a stored and a fresh configuration compare equal)."""
    return json.loads(dumps(data))


# ---------------------------------------------------------------- checks before any trial
def check_scenario(scenario: Scenario) -> None:
    """Refuse, before any work, a scenario whose runs cannot succeed.

    Checks what :func:`filter_zoo.world.simulation.simulate` would refuse on
    every run (a fixed start or kidnap pose that is not valid in the arena, a
    Gaussian start with no valid pose within its draw's attempts,
    more than :data:`~filter_zoo.world.simulation.MAX_STEPS` steps) and a
    controller whose commands overflow the bound's arithmetic (the process
    noise ``G M G^T`` at its top speed and turn rate, summed over the run,
    must be finite).

    Raises
    ------
    ValueError
        Naming the scenario, the field and the value.
    """
    where = f"scenario {scenario.name!r}"
    steps = int(math.floor(scenario.duration / scenario.dt + 1e-9))
    if steps > MAX_STEPS:
        raise ValueError(
            f"{where}: duration must be at most {MAX_STEPS} control periods ({MAX_STEPS * scenario.dt:g} s "
            f"at dt={scenario.dt}), got {scenario.duration!r}"
        )
    try:
        # A fixed start is checked exactly; a Gaussian one must give a valid pose within the draw's attempts.
        scenario.start.draw(scenario.arena, np.random.default_rng(0))
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    if scenario.kidnap_pose is not None and not scenario.arena.is_valid(np.array(scenario.kidnap_pose)):
        raise ValueError(f"{where}: kidnap_pose {scenario.kidnap_pose} is outside the walls or inside an obstacle")
    for speed_key, turn_key in (("u", "w"), ("u_max", "w_max")):
        if hasattr(scenario.controller, speed_key):
            u, w = float(getattr(scenario.controller, speed_key)), float(getattr(scenario.controller, turn_key))
            try:
                with np.errstate(all="ignore"):
                    _, G = unicycle_jacobians(np.zeros(3), u, w, scenario.dt)
                    process = G @ scenario.odometry_noise.covariance(u, w) @ G.T * steps
                    overflows = not (np.isfinite(process).all() and math.isfinite(abs(u) * scenario.duration))
            except OverflowError:
                overflows = True
            if overflows:
                raise ValueError(
                    f"{where}: controller.{speed_key}={u!r}, controller.{turn_key}={w!r} overflow over "
                    f"{scenario.duration} s; use physical speeds"
                )


# ---------------------------------------------------------------- the sweep
def run_sweep(
    scenarios: Sequence[Scenario],
    estimators: Sequence[EstimatorConfig],
    runs: int,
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
    """Run every missing trial of ``scenarios x estimators x range(runs)`` into ``out``.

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
    workers : int, optional
        Local processes (default ``os.cpu_count()``; 1 runs in this process).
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
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or not 1 <= runs <= MAX_RUNS:
        raise ValueError(f"runs must be an integer in [1, {MAX_RUNS}], got {runs!r}")
    if isinstance(root_seed, bool) or not isinstance(root_seed, (int, np.integer)) or root_seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {root_seed!r}")
    root_seed = int(root_seed)
    if not scenarios:
        raise ValueError("scenarios must name at least one scenario")
    if not estimators:
        raise ValueError("estimators must name at least one estimator")
    # One estimator under two spellings (defaults given or not, parameters reordered) has one default
    # label and runs once; explicitly different labels are kept apart on purpose.
    unique: dict[tuple[str, str], EstimatorConfig] = {}
    for estimator in estimators:
        unique.setdefault((estimator.spec, estimator.label), estimator)
    estimators = list(unique.values())
    labels = [estimator.label for estimator in estimators]
    duplicated = sorted({label for label in labels if labels.count(label) > 1})
    if duplicated:
        raise ValueError(f"estimator labels must be distinct, got {duplicated[0]!r} more than once")
    names = [scenario.name for scenario in scenarios]
    if len(set(names)) != len(names):
        raise ValueError(f"scenario names must be distinct, got {names}")
    for scenario in scenarios:
        check_scenario(scenario)
        model = scenario.model()
        for estimator in estimators:
            estimator.check(model)
    store = ResultsStore(out)
    store.check_writable()
    sweep = _Sweep(scenarios, estimators, int(runs), root_seed, command)
    with store.lock(), sigterm_as_interrupt():
        _run_locked(store, sweep, retry_failed, executor, workers, scheduler, progress)
    return store


def _run_locked(
    store: ResultsStore,
    sweep: _Sweep,
    retry_failed: bool,
    executor: Executor | None,
    workers: int | None,
    scheduler: str | None,
    progress: bool | None,
) -> None:
    scenarios, estimators, runs, root_seed = sweep.scenarios, sweep.estimators, sweep.runs, sweep.root_seed
    store.write_config(_merged_config(store, sweep))
    # Only the lock holder gets here, so these temporaries are a dead sweep's, never a live one's.
    _remove_stale_temporaries(store.path)
    for line in store.quarantine_damaged():
        print(f"{PROGRAM}: warning: {line}", file=sys.stderr)

    done = store.finished()
    if retry_failed:
        done = {key for key in done if store.trial_meta(*key)["status"] == "ok"}
    pending: dict[tuple[str, int], list[EstimatorConfig]] = {}
    stored_runs = {(name, run) for name, _, run in store.finished()}
    for scenario in scenarios:
        for run in range(int(runs)):
            todo = [e for e in estimators if (scenario.name, e.label, run) not in done]
            if todo:
                pending[(scenario.name, run)] = todo
            elif (scenario.name, run) in stored_runs and not store.has_recording(scenario.name, run):
                # Its trials are kept but its recording was quarantined: simulate it again (same seed, same
                # bytes) so the bound still covers every run the trials cover.
                pending[(scenario.name, run)] = []
    by_name = {scenario.name: scenario for scenario in scenarios}
    total = sum(len(todo) for todo in pending.values())

    def close() -> None:
        return None

    own_pool = executor is None
    if executor is None:
        executor, close = make_executor(workers, scheduler)
    futures: dict[Future, tuple[str, str, int]] = {}
    # Each new recording's share of its scenario's bound, computed by the worker that simulated it.
    shares: dict[tuple[str, int], tuple[np.ndarray, np.ndarray | None]] = {}
    try:
        with ProgressBar(
            total=total, desc="trials", unit="trial", disable=None if progress is None else not progress
        ) as bar:

            def submit_trials(name: str, run: int, recording: Recording) -> None:
                for estimator in pending[(name, run)]:
                    future = executor.submit(trial_task, by_name[name], estimator, recording, run, root_seed)
                    futures[future] = ("trial", name, run)

            for name, run in pending:
                if store.has_recording(name, run):
                    submit_trials(name, run, store.recording(name, run))
                else:
                    futures[executor.submit(simulate_task, by_name[name], run, root_seed)] = ("simulate", name, run)
            while futures:
                finished, _ = wait(list(futures), return_when=FIRST_COMPLETED)
                for future in finished:
                    kind, name, run = futures.pop(future)
                    if kind == "simulate":
                        status, value, *share = future.result()
                        if status == "ok":
                            store.save_recording(name, run, value)
                            shares[(name, run)] = (value.times, share[0])
                            # Every estimator gets the stored bytes, not the in-memory copy.
                            submit_trials(name, run, store.recording(name, run))
                        else:
                            for estimator in pending[(name, run)]:
                                store.save_trial(
                                    failed_trial(name, estimator.label, run, f"simulation failed:\n{value}")
                                )
                                bar.update()
                    else:
                        store.save_trial(future.result())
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

    for line in update_bounds(store, scenarios, shares):
        print(f"{PROGRAM}: warning: {line}", file=sys.stderr)
    store.write_summary()


def update_bounds(
    store: ResultsStore,
    scenarios: Iterable[Scenario],
    shares: dict[tuple[str, int], tuple[np.ndarray, np.ndarray | None]] | None = None,
) -> list[str]:
    """Recompute each scenario's bound over exactly the recordings its stored trials used.

    Those are the runs with a stored trial (a sweep re-run with fewer
    ``runs`` keeps dividing by the bound of all the trials it tabulates).
    ``shares`` holds, per ``(scenario, run)``, the recording's times and its
    ``J_k^-1`` as its worker computed them (``None`` if that failed); the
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
                inverses: list[np.ndarray] = []
                for run in runs:
                    run_times, share = shares.get((scenario.name, run), (None, None))
                    if run_times is None or share is None:
                        # Not simulated in this sweep, or its worker's computation failed: redo it
                        # here, where a failure is reported.
                        recording = store.recording(scenario.name, run)
                        run_times, share = recording.times, inverse_information(recording, scenario.prior(recording))
                    times = run_times if times is None else times
                    inverses.append(share)
                bound = average_bound(np.asarray(times), inverses)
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
