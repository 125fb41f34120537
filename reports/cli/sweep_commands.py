"""``filter-zoo run``, ``exercises`` and ``report``: the subcommands that run sweeps into a results directory.

``run`` and ``report`` run their sweeps through one function,
:func:`run_passes`; ``report`` without ``DIR`` chooses its run counts
sequentially (:mod:`filter_zoo.comparisons.judging.report_sweep`), then computes the
assignment's exercises and the Gaussian filters' cost split beside the sweep.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from filter_zoo.comparisons.judging.sequential import SAFETY_SECONDS
from filter_zoo.comparisons.measures.cost_split import measure_cost_split
from filter_zoo.comparisons.scenarios import Scenario
from filter_zoo.comparisons.sweeps.plan import DEFAULT_OUT, DEFAULT_SEED, sweep_plan
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, split_estimators
from filter_zoo.reports.cli.arguments import (
    PROGRAM,
    CommandError,
    add_subcommand,
    add_world_options,
    chosen_scenarios,
    command_line,
    duration,
    positive_int,
    seed,
)
from filter_zoo.world.compiling import COMPILE_CLOCK
from filter_zoo.world.validation import shorten

#: Columns of the table ``run`` prints when it finishes.
_HEADLINE = (
    "scenario",
    "estimator",
    "runs",
    "failed",
    "success_rate",
    "position_rmse_pooled",
    "pooled_rmse_to_bound",
    "mean_nees",
    "step_cost_mean",
)


def run_passes(
    passes: Sequence[tuple[Sequence[Scenario], Sequence[EstimatorConfig]]],
    runs: int,
    root_seed: int,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    command: Sequence[str] | None = None,
    retry_failed: bool = False,
    announce: bool = False,
) -> Any:
    """Run every ``(scenarios, estimators)`` pass at ``runs`` runs into one results directory, as one sweep.

    Returns the :class:`ResultsStore`.

    Every estimator is built on every scenario of its pass first, so unknown
    names or bad parameters fail before any work (and before anything is
    written). The passes' trials share the workers
    (:func:`~filter_zoo.comparisons.sweeps.runner.run_passes`): no pass waits for
    the last trial of the one before. ``announce`` prints the passes on
    stderr before they start.
    """
    from filter_zoo.comparisons.sweeps.request import SweepPass
    from filter_zoo.comparisons.sweeps.runner import run_passes as run_all

    for scenarios, configs in passes:
        for config in configs:
            for scenario in scenarios:
                config.build(scenario.model())
    if announce:
        for scenarios, configs in passes:
            print(
                f"{PROGRAM}: running {', '.join(s.name for s in scenarios)} x {len(configs)} estimators x "
                f"{runs} runs into {out}",
                file=sys.stderr,
                flush=True,
            )
    return run_all(
        [SweepPass(scenarios, configs, runs) for scenarios, configs in passes],
        root_seed,
        out,
        workers=workers,
        scheduler=scheduler,
        command=command,
        retry_failed=retry_failed,
    )


def handle_run(args: argparse.Namespace) -> int:
    """Run a sweep into a results directory and print its headline table (exit status 1 if every trial failed)."""
    scenarios = chosen_scenarios(args.scenarios, args.duration, args.ray_caster)
    estimators = split_estimators(args.estimators)
    store = run_passes(
        [(scenarios, estimators)],
        args.runs,
        args.seed,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        command=command_line(args),
        retry_failed=args.retry_failed,
    )
    summary = store.summary()
    failed = int((summary["status"] == "failed").sum()) if len(summary) else 0
    table = store.aggregate()
    columns = [c for c in _HEADLINE if c in table]
    if len(table) and columns:
        print(table[columns].to_string(index=False, float_format=lambda value: f"{value:.4g}"))
    print(f"{len(summary)} trials in {store.path} ({failed} failed); table: {store.summary_path}")
    print(f"{PROGRAM}: {COMPILE_CLOCK.line()}", file=sys.stderr)
    asked = (
        summary[
            summary["scenario"].isin([s.name for s in scenarios])
            & summary["estimator"].isin([e.label for e in estimators])
            & (summary["run"] < args.runs)
        ]
        if len(summary)
        else summary
    )
    if len(asked) and (asked["status"] != "ok").all():
        first = asked.iloc[0]
        lines = str(first["error"]).strip().splitlines() or [""]
        error = lines[-1].strip()  # a traceback's last line is the exception
        print(
            f"{PROGRAM}: error: every one of the {len(asked)} trials asked for failed (kept in {store.path}); the "
            f"first, {first['scenario']}/{first['estimator']}/run {first['run']}: {shorten(error, 200)}",
            file=sys.stderr,
        )
        return 1
    return 0


def handle_exercises(args: argparse.Namespace) -> int:
    """Compute the assignment's Exercises 1-3 into a results directory (resumable)."""
    from filter_zoo.comparisons.exercises import exercise_settings, run_exercises

    store = run_exercises(args.directory, exercise_settings(quick=args.quick))
    print(f"exercises stored in {store.path}")
    return 0


def handle_report(args: argparse.Namespace) -> int:
    """Run the default sweep and the exercises (or read DIR), then write the HTML report."""
    from filter_zoo.reports.build import VERDICT_TEXT, build_report

    out = Path(args.out)
    if args.directory is not None:
        results = Path(args.directory)
        if not results.is_dir():
            raise CommandError(f"results directory {str(results)!r} does not exist")
        chosen = ("runs", "scenarios", "estimators", "time_limit")
        if any(getattr(args, name) is not None for name in chosen):
            raise CommandError(
                "--runs, --scenarios, --estimators and --time-limit choose a new sweep; they cannot be used with DIR"
            )
    else:
        results = _run_report_sweep(args, out)
    index = build_report(results, out, command=command_line(args), allow_plugins=args.allow_plugins)
    verdict_text = index.parent / VERDICT_TEXT
    if verdict_text.exists():
        print(verdict_text.read_text(encoding="utf-8"), end="")
    print(f"report written to {index}")
    print(f"{PROGRAM}: {COMPILE_CLOCK.line()}", file=sys.stderr)
    return 0


def handle_migrate(args: argparse.Namespace) -> int:
    """Bring a results directory of an earlier version up to this one (:meth:`ResultsStore.migrate`)."""
    from filter_zoo.comparisons.store import ResultsStore

    path = Path(args.directory)
    if not (path / "trials").is_dir():
        raise CommandError(f"{str(path)!r} is not a results directory (no trials/ folder)")
    renamed, rewritten = ResultsStore(path).migrate()
    print(f"{path}: {rewritten} trial file(s) re-encoded, {renamed} renamed; summaries.npz and summary.csv written")
    return 0


def _run_report_sweep(args: argparse.Namespace, out: Path) -> Path:
    """Run what ``report`` asks for into ``OUT/results`` (``OUT/results-quick`` for ``--quick``).

    Without ``--runs`` (and without ``--quick``) the run counts follow the registered design
    (:mod:`filter_zoo.comparisons.judging.report_sweep`); ``--runs N`` forces N runs everywhere.
    """
    from filter_zoo.comparisons.exercises import exercise_settings, run_exercises
    from filter_zoo.comparisons.judging import report_sweep
    from filter_zoo.comparisons.judging.sequential import Budget
    from filter_zoo.comparisons.sweeps.executors import make_executor

    designed = args.runs is None and not args.quick
    if not designed and args.time_limit is not None:
        raise CommandError("--time-limit bounds the report's designed sweep; it cannot be used with --runs or --quick")
    plan = sweep_plan(args.scenarios, args.estimators, args.runs, args.quick)
    results = out / ("results-quick" if args.quick else "results")
    passes = [(chosen_scenarios(names, plan.duration), split_estimators(text)) for names, text in plan.passes]
    if not designed:
        run_passes(
            passes, plan.runs, args.seed, results, workers=args.workers, command=command_line(args), announce=True
        )
    else:
        from filter_zoo.comparisons.sweeps.runner import compile_before_workers

        # The looks' pool starts now, before any sweep has compiled a kernel: compile what its workers will call.
        compile_before_workers(((s, e) for scenarios, configs in passes for s in scenarios for e in configs), args.seed)
        executor, close = make_executor(args.workers)
        try:
            design = report_sweep.run_report_sweep(
                passes,
                args.seed,
                results,
                run_table=lambda runs: run_passes(
                    passes, runs, args.seed, results, workers=args.workers, command=command_line(args), announce=True
                ),
                budget=Budget(args.time_limit if args.time_limit is not None else SAFETY_SECONDS),
                executor=executor,
                command=command_line(args),
            )
        finally:
            close()
        matched = design.frontier.get("label") or f"no match ({design.frontier.get('status')})"
        print(
            f"{PROGRAM}: designed runs: {len(design.looks_done)} look(s) for {len(design.readings)} registered "
            f"readings; frontier: {matched}; {len(design.cut_short)} stopped by the time limit",
            file=sys.stderr,
            flush=True,
        )
    print(f"{PROGRAM}: running the assignment's exercises into {results}", file=sys.stderr, flush=True)
    run_exercises(results, exercise_settings(quick=args.quick))
    measure_cost_split(results, quick=args.quick)  # the Gaussian filters' step by part, for the cost claim
    print(f"{PROGRAM}: the sweep is in {results}; building the report in {out}", file=sys.stderr, flush=True)
    return results


#: The one-line help (in ``filter-zoo --help``) and the description (in its own ``--help``) of each subcommand here.
_TEXTS = {
    "run": (
        "run a Monte Carlo sweep into a results directory",
        "Run every estimator on the same recordings of each SCENARIO, N runs each, into DIR "
        "(resumable: finished trials are skipped). Estimator specs: name, name:key=value, "
        "package.module:Class[:key=value], comma-separated.",
    ),
    "exercises": (
        "compute the assignment's Exercises 1-3 into a results directory",
        "Run the assignment's integration, control and particle-filter exercises (seeded) into "
        "DIR/exercises, for `filter-zoo report DIR` to show. Resumable: stored runs are kept and not run again.",
    ),
    "report": (
        "run the default comparison (or read DIR) and write an HTML report",
        "Without DIR: run the default sweep (see --scenarios, --estimators, --runs) and the assignment's "
        "exercises into OUT/results, then write OUT/index.html. Run counts are fixed before any data: table runs of "
        "every scenario and estimator, then each registered part (i) claim at looks whose run counts come from its "
        "margin and the power wanted (Bonferroni over the tests and looks keeps the error rate); --time-limit is "
        "only a safety limit; --runs N forces N runs. With DIR: build the report from that results directory "
        "without running, simulating or importing anything named in it.",
    ),
    "migrate": (
        "bring a results directory of an earlier version up to this one",
        "Rewrite DIR's trial files of earlier versions in the compressed column layout (metadata kept as it is), "
        "rename folders of the old label encoding, quarantine damaged files, and write summaries.npz and "
        "summary.csv. Holds DIR's write lock; safe to run again.",
    ),
}


def add_migrate(subparsers: argparse._SubParsersAction) -> None:
    """Add ``migrate`` to the ``filter-zoo`` parser."""
    migrate = add_subcommand(subparsers, "migrate", *_TEXTS["migrate"], handle_migrate)
    migrate.add_argument("directory", metavar="DIR", help="a results directory")


def add_run(subparsers: argparse._SubParsersAction) -> None:
    """Add ``run`` to the ``filter-zoo`` parser."""
    run = add_subcommand(subparsers, "run", *_TEXTS["run"], handle_run)
    run.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="built-in names or .toml files")
    run.add_argument(
        "--estimators", required=True, help="comma-separated estimator specs, e.g. 'pf:particle_count=2000,ekf'"
    )
    run.add_argument("--runs", type=positive_int, default=10, help="runs per scenario (default: 10)")
    run.add_argument("--seed", type=seed, default=0, help="root seed (default: 0)")
    run.add_argument("--out", required=True, metavar="DIR", help="results directory")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, help="local worker processes (default: all cores; 1 = serial)")
    where.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address, e.g. tcp://host:8786")
    run.add_argument("--retry-failed", action="store_true", help="run trials stored as failed again")
    add_world_options(run)


def add_exercises(subparsers: argparse._SubParsersAction) -> None:
    """Add ``exercises`` to the ``filter-zoo`` parser."""
    exercises = add_subcommand(subparsers, "exercises", *_TEXTS["exercises"], handle_exercises)
    exercises.add_argument("directory", metavar="DIR", help="results directory (created if missing)")
    exercises.add_argument(
        "--quick",
        action="store_true",
        help="short exercises: Exercise 2 on 2 seeds of 30 s, Exercise 3 on 2 runs of 10 s per setting",
    )


def add_report(subparsers: argparse._SubParsersAction) -> None:
    """Add ``report`` to the ``filter-zoo`` parser."""
    report = add_subcommand(subparsers, "report", *_TEXTS["report"], handle_report)
    report.add_argument(
        "directory", nargs="?", help="an existing results directory (from `filter-zoo run` or a previous report)"
    )
    report.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default: {DEFAULT_OUT})")
    report.add_argument(
        "--runs",
        type=positive_int,
        help="force N Monte Carlo runs per scenario and estimator (default: the registered design, from power)",
    )
    report.add_argument(
        "--time-limit",
        "--budget-seconds",  # the option's name before 0.3
        dest="time_limit",
        type=duration,
        help=f"wall-clock safety limit (s) of the designed sweep's looks (default {SAFETY_SECONDS:g}); it never "
        "chooses a run count: a look that would start past it is not started, and the claims it would have "
        "decided say so",
    )
    report.add_argument(
        "--allow-plugins",
        action="store_true",
        help="with DIR: allow importing plug-in estimators (module:Class) named in the results, to re-run one "
        "for the animation (default: nothing named in DIR is imported)",
    )
    report.add_argument("--scenarios", help="comma-separated scenario names (default: the report's standard set)")
    report.add_argument("--estimators", help="comma-separated estimator specs, e.g. 'pf:particle_count=500,ekf'")
    report.add_argument("--seed", type=seed, default=DEFAULT_SEED, help=f"root seed (default: {DEFAULT_SEED})")
    report.add_argument("--workers", type=positive_int, help="worker processes (default: all cores)")
    report.add_argument(
        "--quick",
        action="store_true",
        help="smoke-sized run: 2 runs, short scenarios, few estimators, short exercises (no effect with DIR)",
    )
