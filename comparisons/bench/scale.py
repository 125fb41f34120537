"""The ``store_scale`` and ``dask_sweep`` cases of ``filter-zoo bench``: how the results store grows.

``store_scale`` writes synthetic stores of 10^3, 3 x 10^3 and 10^4 trials
of the default scenario's shape: copies, under
every run index, of one real ``ekf`` and one real ``pf`` trial (default
parameters) on one ``tracking`` run of 60 s (601 rows), each copy's means
shifted and step times scaled by its own random amount (so every trial's
metrics, and its summaries-table record, differ as real runs' do), written through
:meth:`~filter_zoo.comparisons.store.ResultsStore.save_trial` and
:meth:`~filter_zoo.comparisons.store.ResultsStore.write_summary`, then times,
in a fresh :class:`~filter_zoo.comparisons.store.ResultsStore`:

* ``aggregate``: :meth:`~ResultsStore.summary` and :meth:`~ResultsStore.aggregate`
  (what every table of a report reads);
* ``report_data``: ``aggregate`` plus the per-step arrays the report's figures
  read (times, truth, means and covariances of the runs
  :func:`~filter_zoo.comparisons.store.tables.drawn_runs` picks per estimator):
  everything ``filter-zoo report DIR`` reads that grows with the trials;
* ``report``: ``filter-zoo report DIR`` itself, in a fresh process (wall time and
  the child's CPU time): imports, reads, every figure and the page. The store has
  no recordings or bounds, so the sections that need them say so and draw less.

Each figure is fitted by least squares as ``a + b n`` and as ``c n^k``; the
exponent ``k`` shows whether the growth is linear (``k`` near 1) and the
linear fit extrapolates to 10^5 trials, as do the bytes per trial.

``dask_sweep`` runs a real sweep (``tracking`` shortened to 2 s on the analytic
caster, ``ekf`` and ``pf:particle_count=100``, 1,000 runs: 2,000 trials;
``--quick``: 10 runs) on a local Dask cluster of 2 worker processes, through
``--scheduler``'s path. Without ``dask[distributed]`` it prints one line
saying so and how to install it.

Neither runs under ``--quick`` unless named (``--case store_scale``; then with
stores of 20, 50 and 100 trials of a 10 s run, and a 20-trial Dask sweep).
"""

from __future__ import annotations

import dataclasses
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.comparisons.bench.harness import SEED, BenchInputs, Timing, bench_case, clock_columns, elapsed, now
from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.comparisons.store.tables import drawn_runs
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, TrialResult
from filter_zoo.world.recording import Recording

#: Trials per synthetic store, full and ``--quick``.
STORE_SIZES = {"full": (1_000, 3_000, 10_000), "quick": (20, 50, 100)}
#: The extrapolation's size.
TARGET_TRIALS = 100_000
#: Simulated seconds of the template trials, full (the tracking scenario's own 60 s) and ``--quick``.
TEMPLATE_SECONDS = {"full": 60.0, "quick": 10.0}
#: Estimators of the template trials (their defaults, as the report runs them).
TEMPLATE_ESTIMATORS = ("ekf", "pf")
#: Runs per estimator of the Dask sweep, full and ``--quick``.
DASK_RUNS = {"full": 1_000, "quick": 10}


def _tracking(seconds: float) -> Any:
    from filter_zoo.comparisons.scenarios import get_scenario

    return dataclasses.replace(get_scenario("tracking").with_duration(seconds), ray_caster="analytic")


def template_trials(seconds: float) -> list[TrialResult]:
    """One real trial per :data:`TEMPLATE_ESTIMATORS` on one ``tracking`` run of ``seconds`` (analytic caster).

    The synthetic stores are copies of these under every run index, so each
    file compresses and aggregates as a real one does.
    """
    from filter_zoo.comparisons.sweeps.workers import simulate_task, trial_task

    scenario = _tracking(seconds)
    status, recording, *_ = simulate_task(scenario, 0, SEED)
    if not isinstance(recording, Recording):
        raise RuntimeError(f"the template run failed to simulate ({status}):\n{recording}")
    return [trial_task(scenario, EstimatorConfig(name), recording, 0, SEED) for name in TEMPLATE_ESTIMATORS]


def synthetic_copy(template: TrialResult, run: int, rng: np.random.Generator) -> TrialResult:
    """``template`` as run ``run``: means shifted by up to 1 cm and step times scaled by 0.9-1.1 (drawn from ``rng``)."""
    shift = rng.uniform(-0.01, 0.01, 3)
    scale = rng.uniform(0.9, 1.1)
    timings = {
        name: getattr(template, name) * scale for name in ("predict_wall", "predict_cpu", "update_wall", "update_cpu")
    }
    return dataclasses.replace(template, run=run, means=template.means + shift, **timings)


def _fits(sizes: list[float], seconds: list[float]) -> tuple[float, float, float]:
    """``(a, b, k)``: least squares ``a + b n`` and the exponent of ``c n^k``."""
    n, t = np.asarray(sizes, dtype=float), np.maximum(np.asarray(seconds, dtype=float), 1e-9)
    b, a = np.polyfit(n, t, 1)
    k = np.polyfit(np.log(n), np.log(t), 1)[0]
    return float(a), float(b), float(k)


def _store_bytes(path: Path) -> int:
    return sum(entry.stat().st_size for entry in path.rglob("*") if entry.is_file())


def _read_like_a_report(path: Path) -> None:
    store = ResultsStore(path)
    summary = store.summary()
    store.aggregate(summary=summary)
    ok = summary[summary["status"] == "ok"]
    for (scenario, label), rows in ok.groupby(["scenario", "estimator"]):
        for run in drawn_runs(sorted(int(run) for run in rows["run"])):
            store.per_step(scenario, label, run, ("times", "true_poses", "means", "covs"))


def _time_report(path: Path, out: Path) -> Timing:
    """``filter-zoo report DIR`` in a fresh process: wall time and the child's CPU time (s)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    completed = subprocess.run(
        [sys.executable, "-m", "filter_zoo.reports.cli", "report", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if completed.returncode != 0:
        raise RuntimeError(f"report of the synthetic store failed: {completed.stderr.strip()[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return Timing(wall, cpu)


@bench_case("store_scale", quick=False)
def store_scale(inputs: BenchInputs) -> dict[str, Any]:
    """Size, aggregation and report reads of synthetic stores of growing size, fitted and extrapolated."""
    kind = "quick" if inputs.sizes["ray_poses"] < 20_000 else "full"
    rows = []
    templates = template_trials(TEMPLATE_SECONDS[kind])
    folder = Path(tempfile.mkdtemp(prefix="filter-zoo-bench-store-"))
    try:
        for count in STORE_SIZES[kind]:
            path = folder / f"store-{count}"
            store = ResultsStore(path)
            rng = np.random.default_rng(SEED)
            start = now()
            with store.lock():
                for index in range(count):
                    template = templates[index % len(templates)]
                    store.save_trial(synthetic_copy(template, index // len(templates), rng))
                store.write_summary()
            written = elapsed(start, now())
            start = now()
            ResultsStore(path).aggregate(summary=ResultsStore(path).summary())
            aggregated = elapsed(start, now())
            start = now()
            _read_like_a_report(path)
            read = elapsed(start, now())
            report = _time_report(path, folder / f"report-{count}")
            size = _store_bytes(path)
            rows.append(
                {
                    "trials": count,
                    "megabytes": size / 1e6,
                    **clock_columns(written, 1.0, "write_s", "write_cpu_s"),
                    **clock_columns(aggregated, 1.0, "aggregate_s", "aggregate_cpu_s"),
                    **clock_columns(read, 1.0, "report_data_s", "report_data_cpu_s"),
                    **clock_columns(report, 1.0, "report_s", "report_cpu_s"),
                }
            )
            shutil.rmtree(path, ignore_errors=True)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    sizes = [float(row["trials"]) for row in rows]
    summary: dict[str, float] = {"bytes_per_trial": float(rows[-1]["megabytes"] * 1e6 / sizes[-1])}
    summary["gigabytes_1e5"] = summary["bytes_per_trial"] * TARGET_TRIALS / 1e9
    for name, cpu in (
        ("aggregate_s", "aggregate_cpu_s"),
        ("report_data_s", "report_data_cpu_s"),
        ("report_s", "report_cpu_s"),
    ):
        for key, column in ((name, name), (f"{name}_cpu", cpu)):
            a, b, k = _fits(sizes, [row[column] for row in rows])
            clock = "_cpu" if key.endswith("_cpu") else ""
            summary[f"{name}_growth{clock}"] = k
            summary[f"{name}_1e5{clock}"] = max(a + b * TARGET_TRIALS, 0.0)
    return {
        "title": f"Results store at scale: synthetic trials of the default scenario's shape, extrapolated to "
        f"{TARGET_TRIALS:,} by the linear fit a + b n (growth exponent k of c n^k: 1 = linear)",
        "rows": rows,
        "summary": summary,
    }


@bench_case("dask_sweep", quick=False)
def dask_sweep(inputs: BenchInputs) -> dict[str, Any]:
    """A sweep on a local Dask cluster of 2 worker processes (one line instead if Dask is missing)."""
    from filter_zoo.comparisons.sweeps.runner import run_sweep

    kind = "quick" if inputs.sizes["ray_poses"] < 20_000 else "full"
    runs = DASK_RUNS[kind]
    try:
        from dask.distributed import LocalCluster
    except ImportError:
        return {
            "title": "Dask sweep: skipped, dask[distributed] is not installed (pip install 'filter-zoo[dask]')",
            "rows": [],
            "summary": {},
        }
    scenario = _tracking(2.0)
    estimators = [EstimatorConfig("ekf"), EstimatorConfig("pf", {"particle_count": 100})]
    folder = Path(tempfile.mkdtemp(prefix="filter-zoo-bench-dask-"))
    try:
        with LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        ) as cluster:
            start = now()
            store = run_sweep(
                [scenario], estimators, runs, SEED, folder, scheduler=cluster.scheduler_address, progress=False
            )
            timing = elapsed(start, now())
        trials = len(store.summary())
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return {
        "title": "Dask sweep: tracking (2 s, analytic) x ekf, pf:particle_count=100 on a local cluster of 2 workers",
        "rows": [
            {
                "sweep": f"{trials} trials",
                "trials": trials,
                **clock_columns(timing, 1.0, "wall_s", "parent_cpu_s"),
                "trials_per_min": 60.0 * trials / max(timing.wall, 1e-9),
            }
        ],
        "summary": {"trials_per_min": 60.0 * trials / max(timing.wall, 1e-9), "cpu_count": float(os.cpu_count() or 1)},
    }
