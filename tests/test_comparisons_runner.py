"""The Monte Carlo runner: determinism across executors, stream independence, resume after a kill, failures."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from filter_zoo.comparisons.measures.metrics import converged_bound_rms
from filter_zoo.comparisons.scenarios import SCENARIOS, Scenario
from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.comparisons.store.columns import QUANTUM, ROUNDED_BITS
from filter_zoo.comparisons.sweeps import executors
from filter_zoo.comparisons.sweeps.executors import start_method
from filter_zoo.comparisons.sweeps.runner import run_sweep
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.comparisons.sweeps.workers import estimator_seed, world_seed
from filter_zoo.estimators import Estimate, Estimator, Model
from filter_zoo.estimators.priors import Prior
from filter_zoo.world.kinematics import unicycle_jacobians, unicycle_step

TESTS = Path(__file__).resolve().parent


class NoisyOdometry(Estimator):
    """Test estimator: dead reckoning on odometry re-jittered from its stream, so results depend on the seed.

    ``fail_at`` raises on that predict (a failing trial). The environment variable
    ``NOISY_ODOMETRY_DELAY`` (seconds per update) slows it down without changing
    its parameters, so a slowed sweep and a fast one file results under the same labels.
    """

    description = "test-only dead reckoning with a sampled jitter"

    def __init__(self, model: Model, *, jitter: float = 1.0, fail_at: int = -1) -> None:
        super().__init__(model)
        self.jitter = jitter
        self.fail_at = fail_at

    def _reset(self, prior: Prior) -> None:
        self.mean, self.cov = prior.moments(self.model.arena)
        self.steps = 0

    def _predict(self, u: float, w: float, dt: float) -> None:
        self.steps += 1
        if self.steps == self.fail_at:
            raise RuntimeError("deliberate failure in predict")
        F, G = unicycle_jacobians(self.mean, u, w, dt)
        noisy_u, noisy_w = self.model.odometry.sample(u, w, self.rng)
        self.mean = unicycle_step(self.mean, u + self.jitter * (noisy_u - u), w + self.jitter * (noisy_w - w), dt)
        self.cov = F @ self.cov @ F.T + G @ self.model.odometry.covariance(u, w) @ G.T

    def _update(self, ranges: np.ndarray) -> None:
        self.counters["updates"] += 1
        time.sleep(float(os.environ.get("NOISY_ODOMETRY_DELAY", 0.0)))

    def _estimate(self) -> Estimate:
        return Estimate(self.mean.copy(), self.cov.copy())


NOISY = "test_comparisons_runner:NoisyOdometry"


def short(name: str, duration: float = 3.0) -> Scenario:
    """A built-in cut to ``duration`` seconds on the analytic sensor (fast)."""
    return dataclasses.replace(SCENARIOS[name].with_duration(duration), ray_caster="analytic")


@pytest.fixture
def importable_tests(monkeypatch: pytest.MonkeyPatch) -> None:
    """Let worker processes (spawned, or Dask's) import this module by name."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH", "")])))


def assert_same_results(
    first: ResultsStore, second: ResultsStore, scenarios: list[str], labels: list[str], runs: int
) -> None:
    for scenario in scenarios:
        for run in range(runs):
            assert first.recording(scenario, run).equals(second.recording(scenario, run))
            for label in labels:
                a, b = first.trial(scenario, label, run), second.trial(scenario, label, run)
                assert a.ok and b.ok
                assert a.same_estimates(b), (scenario, label, run)
        np.testing.assert_array_equal(first.bound(scenario).covariance, second.bound(scenario).covariance)


def test_serial_processes_and_dask_give_bit_identical_results(tmp_path: Path, importable_tests: None) -> None:
    distributed = pytest.importorskip("dask.distributed")
    chosen = [short("tracking"), short("kidnapped")]
    configs = [EstimatorConfig(NOISY), EstimatorConfig("pf", {"particle_count": 100})]
    labels = [e.label for e in configs]
    serial = run_sweep(chosen, configs, 2, 42, tmp_path / "serial", workers=1, progress=False)
    processes = run_sweep(chosen, configs, 2, 42, tmp_path / "processes", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dask = run_sweep(chosen, configs, 2, 42, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    names = [s.name for s in chosen]
    assert_same_results(serial, processes, names, labels, 2)
    assert_same_results(serial, dask, names, labels, 2)
    # The estimators really are stochastic: another root seed changes them.
    other = run_sweep(chosen[:1], configs[:1], 1, 43, tmp_path / "other", workers=1, progress=False)
    assert not np.array_equal(other.trial("tracking", labels[0], 0).means, serial.trial("tracking", labels[0], 0).means)


def test_adding_an_estimator_changes_no_other_stream(tmp_path: Path) -> None:
    chosen = [short("tracking")]
    alone = run_sweep(chosen, [EstimatorConfig(NOISY)], 2, 7, tmp_path / "alone", workers=1, progress=False)
    extra = EstimatorConfig(NOISY, {"jitter": 2.0})
    together = run_sweep(
        chosen, [extra, EstimatorConfig(NOISY)], 2, 7, tmp_path / "together", workers=1, progress=False
    )
    assert_same_results(alone, together, ["tracking"], [NOISY], 2)
    # A scenario that names another's world gets its recordings, run for run.
    told = dataclasses.replace(
        chosen[0],
        name="tracking-told-more",
        recordings_from="tracking",
        prior_spec=dataclasses.replace(chosen[0].prior_spec, std=(0.1, 0.1, 0.1)),
    )
    paired = run_sweep([told], [EstimatorConfig(NOISY)], 2, 7, tmp_path / "paired", workers=1, progress=False)
    for run in range(2):
        assert paired.recording("tracking-told-more", run).equals(alone.recording("tracking", run))
    # Streams are keyed by names, not positions.
    assert world_seed(7, "tracking", 1).spawn_key != world_seed(7, "global", 1).spawn_key
    assert (
        estimator_seed(7, "tracking", 0, NOISY).generate_state(4).tolist()
        != estimator_seed(7, "tracking", 0, extra.label).generate_state(4).tolist()
    )


def test_failed_trial_is_recorded_with_its_traceback_and_the_sweep_continues(tmp_path: Path) -> None:
    failing = EstimatorConfig(NOISY, {"fail_at": 3})
    store = run_sweep([short("tracking")], [failing, EstimatorConfig(NOISY)], 2, 1, tmp_path, workers=1, progress=False)
    summary = store.summary().set_index(["estimator", "run"])
    assert (summary.loc[failing.label, "status"] == "failed").all()
    assert (summary.loc[NOISY, "status"] == "ok").all()
    assert summary.loc[(failing.label, 0), "error"] == "RuntimeError: deliberate failure in predict"
    trial = store.trial("tracking", failing.label, 0)
    assert trial.error.startswith("Traceback (most recent call last)") and "_predict" in trial.error
    aggregate = store.aggregate().set_index("estimator")
    assert aggregate.loc[failing.label, "failed"] == 2 and aggregate.loc[NOISY, "failed"] == 0
    # A re-run skips finished trials (failed ones too) unless asked to retry them.
    before = store.trial_path("tracking", failing.label, 0).stat().st_mtime_ns
    run_sweep([short("tracking")], [failing, EstimatorConfig(NOISY)], 2, 1, tmp_path, workers=1, progress=False)
    assert store.trial_path("tracking", failing.label, 0).stat().st_mtime_ns == before
    run_sweep([short("tracking")], [failing], 2, 1, tmp_path, workers=1, progress=False, retry_failed=True)
    assert store.trial_path("tracking", failing.label, 0).stat().st_mtime_ns != before


def test_sweep_records_seeds_and_refuses_to_mix_seeds(tmp_path: Path) -> None:
    store = run_sweep(
        [short("tracking")], [EstimatorConfig(NOISY)], 1, 5, tmp_path, workers=1, progress=False, command=["x"]
    )
    config = store.config()
    assert config["root_seed"] == 5 and config["runs"] == 1 and config["command"] == ["x"]
    assert config["spawn_keys"]["scenario_keys"]["tracking"] == world_seed(5, "tracking", 0).spawn_key[1]
    assert config["scenarios"]["tracking"]["duration"] == 3.0
    assert "numpy" in config["versions"]
    trial = store.trial("tracking", NOISY, 0)
    assert trial.info["spawn_key"] == list(estimator_seed(5, "tracking", 0, NOISY).spawn_key)
    with pytest.raises(ValueError, match="seed 5"):
        run_sweep([short("tracking")], [EstimatorConfig(NOISY)], 1, 6, tmp_path, workers=1, progress=False)
    with pytest.raises(ValueError, match="defined differently"):
        run_sweep([short("tracking", 2.0)], [EstimatorConfig(NOISY)], 1, 5, tmp_path, workers=1, progress=False)


def estimators() -> list[EstimatorConfig]:
    """The interrupted sweep's estimators."""
    return [EstimatorConfig(NOISY), EstimatorConfig(NOISY, {"jitter": 0.5})]


def scenarios() -> list[Scenario]:
    """The interrupted sweep's scenarios."""
    return [short("tracking"), short("global")]


_SWEEP_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from filter_zoo.comparisons.sweeps.runner import run_sweep
from test_comparisons_runner import estimators, scenarios
if __name__ == "__main__":
    run_sweep(scenarios(), estimators(), 4, 9, sys.argv[1], workers=2, progress=False)
"""


def test_a_sweep_killed_mid_way_resumes_without_loss_or_duplicates(tmp_path: Path, importable_tests: None) -> None:
    interrupted = tmp_path / "interrupted"
    script = tmp_path / "sweep.py"
    script.write_text(_SWEEP_SCRIPT.format(tests=str(TESTS)))
    # 10 ms per update: 0.3 s per trial, so the sweep is surely still running after its first files.
    environment = {**os.environ, "NOISY_ODOMETRY_DELAY": "0.01"}
    process = subprocess.Popen([sys.executable, str(script), str(interrupted)], start_new_session=True, env=environment)
    trials = interrupted / "trials"
    deadline = time.monotonic() + 120
    try:
        while len(list(trials.glob("*/*/run-*.npz"))) < 3:
            assert process.poll() is None, "the sweep finished before it could be killed; give it more work"
            assert time.monotonic() < deadline, "no trial files appeared"
            time.sleep(0.02)
    finally:
        # The whole session: the sweep and its worker processes, mid-write or not.
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert not (interrupted / "summary.csv").exists(), "the sweep had finished; it was not interrupted"
    partial = len(list(trials.glob("*/*/run-*.npz")))
    assert 3 <= partial < 16
    for path in trials.glob("*/*/run-*.npz"):
        ResultsStore(interrupted)._read_meta(path)  # every file that exists is whole

    run_sweep(scenarios(), estimators(), 4, 9, interrupted, workers=1, progress=False)
    run_sweep(scenarios(), estimators(), 4, 9, tmp_path / "complete", workers=1, progress=False)
    first, second = ResultsStore(interrupted), ResultsStore(tmp_path / "complete")
    files = sorted(p.relative_to(interrupted) for p in (interrupted / "trials").rglob("*") if p.is_file())
    assert files == sorted(
        p.relative_to(tmp_path / "complete") for p in (tmp_path / "complete" / "trials").rglob("*") if p.is_file()
    )
    assert len(files) == 16 and not list(interrupted.rglob("*.tmp"))
    summary = first.summary()
    assert len(summary) == 16 and not summary.duplicated(["scenario", "estimator", "run"]).any()
    labels = sorted(summary["estimator"].unique())
    assert_same_results(first, second, ["tracking", "global"], labels, 4)
    assert json.loads((interrupted / "sweep.json").read_text())["root_seed"] == 9


def test_a_killed_worker_process_stops_the_sweep_cleanly_and_a_rerun_completes(
    tmp_path: Path, importable_tests: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    import multiprocessing
    import threading

    monkeypatch.setenv("NOISY_ODOMETRY_DELAY", "0.01")
    out = tmp_path / "results"
    killed: list[int] = []

    def kill_a_worker() -> None:
        deadline = time.monotonic() + 120
        while len(list((out / "trials").glob("*/*/run-*.npz"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        children = multiprocessing.active_children()
        if children:
            killed.append(children[0].pid)
            os.kill(children[0].pid, signal.SIGKILL)

    watcher = threading.Thread(target=kill_a_worker)
    watcher.start()
    try:
        with pytest.raises(RuntimeError, match="worker process died.*re-run the same command"):
            run_sweep(scenarios(), estimators(), 4, 9, out, workers=2, progress=False)
    finally:
        watcher.join()
    assert killed
    partial = len(list((out / "trials").glob("*/*/run-*.npz")))
    assert 2 <= partial < 16
    monkeypatch.delenv("NOISY_ODOMETRY_DELAY")
    store = run_sweep(scenarios(), estimators(), 4, 9, out, workers=1, progress=False)
    summary = store.summary()
    assert len(summary) == 16 and (summary["status"] == "ok").all()
    reference = run_sweep(scenarios(), estimators(), 4, 9, tmp_path / "reference", workers=1, progress=False)
    assert_same_results(store, reference, ["tracking", "global"], sorted(summary["estimator"].unique()), 4)


def test_trial_files_round_trip_with_particle_snapshots_and_diagnostics(tmp_path: Path) -> None:
    chosen = [short("kidnapped", 4.0)]
    store = run_sweep(
        chosen, [EstimatorConfig("pf", {"particle_count": 150})], 1, 2, tmp_path, workers=1, progress=False
    )
    label = "pf[particle_count=150]"
    trial = store.trial("kidnapped", label, 0)
    recording = store.recording("kidnapped", 0)
    # The truth is stored as fixed-point offsets from the stored means: within half a quantum of the recording's.
    assert np.abs(trial.true_poses - recording.poses).max() <= QUANTUM / 2 * (1 + 1e-9)
    # Snapshots at 0, 25, 50, 75 and 100 % of the run and just after the kidnap (step 19 -> row 20, also 50 %).
    assert trial.snapshot_steps.tolist() == [0, 10, 20, 30, 40]
    assert trial.snapshot_poses.shape == (5, 150, 3)
    # Each weight is stored to 11 significant bits, so their sum is 1 to 2**-11.
    np.testing.assert_allclose(trial.snapshot_weights.sum(axis=1), 1.0, rtol=2.0**-ROUNDED_BITS, atol=0)
    assert (trial.diagnostics["particles"] == 150).all()
    metrics = trial.metrics()
    row = store.summary().iloc[0]
    assert row["position_rmse"] == pytest.approx(metrics.position_rmse)
    assert row["particles_mean"] == 150
    # Kidnapped: the ratio is over the converged part of the run only (NaN if it never converged).
    bound = store.bound("kidnapped")
    converged_bound = converged_bound_rms(bound.times, bound.position, metrics.convergence_time)
    expected_ratio = metrics.position_rmse_converged / converged_bound
    assert row["ratio_basis"] == "converged part"
    assert row["rmse_to_bound"] == pytest.approx(expected_ratio, nan_ok=True)
    assert (
        store.scenarios() == ["kidnapped"]
        and store.labels("kidnapped") == [label]
        and store.runs("kidnapped", label) == [0]
    )
    table = store.aggregate().iloc[0]
    assert table["pooled_rmse_to_bound"] == pytest.approx(expected_ratio, nan_ok=True)
    on_disk = (tmp_path / "summary.csv").read_text()
    assert on_disk == store.summary().to_csv(index=False)


def test_workers_fork_only_on_linux_and_while_no_other_thread_runs(monkeypatch):
    monkeypatch.setattr(executors.threading, "active_count", lambda: 1)
    monkeypatch.setattr(executors.sys, "platform", "linux")
    assert start_method() == "fork"
    monkeypatch.setattr(executors.sys, "platform", "darwin")
    assert start_method() == "spawn"
    monkeypatch.undo()
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        assert start_method() == "spawn"
    finally:
        release.set()
        other.join()


def test_a_forked_pool_is_started_before_it_is_returned(monkeypatch):
    """All workers exist when make_executor returns, so a progress bar's thread never exists at a fork."""
    monkeypatch.setattr(executors, "start_method", lambda: "fork")
    executor, close = executors.make_executor(2)
    try:
        assert len(executor._processes) == 2
        pids = {executor.submit(os.getpid).result() for _ in range(8)}
        assert os.getpid() not in pids and pids <= set(executor._processes)
    finally:
        close()


def test_progress_bars_start_no_thread_so_the_next_sweep_can_fork():
    """tqdm's monitor thread, started even by a disabled bar and never stopped, would force spawned workers."""
    import io

    from filter_zoo.comparisons.sweeps.progress import ProgressBar

    before = {thread.ident for thread in threading.enumerate()}
    with ProgressBar(total=2, disable=True) as bar:
        bar.update()
    with ProgressBar(total=2, file=io.StringIO()) as bar:
        bar.update(2)
    assert {thread.ident for thread in threading.enumerate()} == before


#: Set by the test below to a kernel numba has never compiled (no on-disk cache), called by ``CompiledUpdate``.
FRESH_KERNEL = None


class CompiledUpdate(NoisyOdometry):
    """``NoisyOdometry`` whose update calls :data:`FRESH_KERNEL`, a numba kernel compiled at its first call."""

    description = "test-only dead reckoning that calls a freshly compiled kernel in every update"

    def _update(self, ranges: np.ndarray) -> None:
        assert FRESH_KERNEL is not None
        self.counters["updates"] += int(FRESH_KERNEL(np.asarray(ranges, dtype=float)) >= 0)


def test_a_sweeps_kernels_are_compiled_once_before_its_workers_start(tmp_path, monkeypatch):
    """The parent compiles what the trials call before the pool forks: two workers compile nothing themselves."""
    import numba

    from filter_zoo.world.compiling import COMPILE_CLOCK

    @numba.njit(cache=False)
    def count_returns(ranges):
        total = 0.0
        for value in ranges:
            if value < 1e300:
                total += 1.0
        return total

    monkeypatch.setattr(sys.modules[__name__], "FRESH_KERNEL", count_returns)
    monkeypatch.setattr(executors, "start_method", lambda: "fork")
    local, remote = COMPILE_CLOCK.mark(), (COMPILE_CLOCK.remote_seconds, COMPILE_CLOCK.remote_kernels)
    spec = EstimatorConfig("test_comparisons_runner:CompiledUpdate")
    store = run_sweep([short("tracking")], [spec], 4, 5, tmp_path, workers=2, progress=False)
    assert (store.summary()["status"] == "ok").all() and len(store.summary()) == 4
    assert COMPILE_CLOCK.mark()[1] - local[1] >= 1  # compiled here, once ...
    assert (COMPILE_CLOCK.remote_seconds, COMPILE_CLOCK.remote_kernels) == remote  # ... and not in the workers
