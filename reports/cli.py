"""The ``filter-zoo`` command line: ``list``, ``simulate``, ``run``, ``bench``, ``exercises``, ``report``, ``import``, ``export``.

One handler per subcommand (``handle_<name>(args) -> int``); ``run`` and
``report`` run their sweeps through one function, :func:`run_passes`.

Estimators are given as ``name`` or ``name:key=value:key=value`` (values are
Python literals, else strings), ``package.module:ClassName`` and
``package.module:ClassName:key=value`` also work; several are separated by
commas (``--estimators pf:particle_count=2000,ekf``; a comma followed by
``key=value`` continues the previous estimator's parameters). Results are
filed under labels such as ``pf[particle_count=2000]``.

``filter-zoo report`` runs the default comparison sweep (a first batch, then
runs added only where a part (i) claim is undecided, within a budget of trials
and wall clock: :mod:`filter_zoo.reports.adaptive`) and the assignment's
exercises into ``filter-zoo-report/results`` and writes
``filter-zoo-report/index.html``; ``filter-zoo report DIR`` builds the report
from an existing results directory without running, simulating or importing
anything named in it (``--allow-plugins`` permits importing plug-ins).

Errors (unknown names, bad parameters, unwritable directories, bad scenario
files) print one line on stderr and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from filter_zoo import estimators
from filter_zoo.comparisons.cost_split import measure_cost_split
from filter_zoo.comparisons.scenarios import Scenario, get_scenario, list_scenarios
from filter_zoo.comparisons.trials import EstimatorConfig
from filter_zoo.reports.adaptive import BUDGET_SECONDS, budget_help
from filter_zoo.reports.log_commands import add_log_commands
from filter_zoo.reports.sweep_plan import DEFAULT_OUT, DEFAULT_SEED, sweep_plan
from filter_zoo.reports.world_commands import add_world_commands

PROGRAM = "filter-zoo"
#: Exit status of a user error.
USAGE_ERROR = 2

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


class CommandError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        # One line instead of usage + message; --help still prints the usage.
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message} (see --help)\n")


# ---------------------------------------------------------------- argument types
def argument_type(
    convert: Callable[[str], Any], accept: Callable[[Any], bool], requirement: str
) -> Callable[[str], Any]:
    """An argparse ``type`` that converts the text and checks it, with a message naming the requirement."""

    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {requirement}, got {text!r}") from None
        if not accept(value):
            raise argparse.ArgumentTypeError(f"must be {requirement}, got {text!r}")
        return value

    return parse


positive_int = argument_type(int, lambda value: value >= 1, "a positive integer")
seed = argument_type(int, lambda value: value >= 0, "an integer >= 0")
duration = argument_type(float, lambda value: 0 < value < float("inf"), "a finite number of seconds > 0")


# ---------------------------------------------------------------- shared pieces
def split_estimators(text: str) -> list[EstimatorConfig]:
    """Parse a comma-separated estimator list (see the module docstring)."""
    specs: list[str] = []
    for token in (part.strip() for part in text.split(",")):
        if not token:
            raise ValueError(f"empty estimator in {text!r}")
        if specs and "=" in token and ":" not in token.split("=", 1)[0]:
            specs[-1] = f"{specs[-1]},{token}"
        else:
            specs.append(token)
    return [EstimatorConfig.parse(spec) for spec in specs]


def chosen_scenarios(names: Sequence[str], duration: float | None, sensor: str | None = None) -> list[Scenario]:
    """The named scenarios (built-in or ``.toml``) with the duration and sensor overrides applied."""
    chosen = []
    for name in names:
        scenario = get_scenario(name)
        if duration is not None:
            scenario = scenario.with_duration(duration)
        if sensor is not None:
            scenario = dataclasses.replace(scenario, sensor=sensor)
        chosen.append(scenario)
    return chosen


#: One pass of a sweep: its scenarios and estimators.
SweepPass = tuple[Sequence[Scenario], Sequence[EstimatorConfig]]


def run_passes(
    passes: Sequence[SweepPass],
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
    """Run every pass into one results directory on one executor; returns the :class:`ResultsStore`.

    Every estimator is built on every scenario of its pass first, so unknown
    names or bad parameters fail before any work (and before anything is
    written). One worker pool serves all passes: starting spawned workers
    (imports, JIT) costs seconds each time. ``announce`` prints each pass on
    stderr as it starts.
    """
    from filter_zoo.comparisons.runner import make_executor, run_sweep

    for scenarios, configs in passes:
        for config in configs:
            for scenario in scenarios:
                config.build(scenario.model())
    store = None
    executor, close = make_executor(workers, scheduler)
    try:
        for scenarios, configs in passes:
            if announce:
                print(
                    f"{PROGRAM}: running {', '.join(s.name for s in scenarios)} x {len(configs)} estimators x "
                    f"{runs} runs into {out}",
                    file=sys.stderr,
                    flush=True,
                )
            store = run_sweep(
                scenarios,
                configs,
                runs,
                root_seed,
                out,
                executor=executor,
                command=command,
                retry_failed=retry_failed,
            )
    finally:
        close()
    return store


def _command(args: argparse.Namespace) -> list[str]:
    """The command line as typed (:func:`main` stores ``argv`` on ``args``)."""
    return [PROGRAM, *(args.argv if getattr(args, "argv", None) is not None else sys.argv[1:])]


# ---------------------------------------------------------------- list, simulate, run
def handle_list(args: argparse.Namespace) -> int:
    """Print scenarios and estimators (plug-ins included) with their descriptions."""
    print("scenarios:")
    for name, description in list_scenarios().items():
        print(f"  {name:<16} {description}")
    print("estimators:")
    for name, description in estimators.available().items():
        print(f"  {name:<16} {description}")
    return 0


def handle_simulate(args: argparse.Namespace) -> int:
    """Simulate one run of a scenario into a recording file."""
    (scenario,) = chosen_scenarios([args.scenario], args.duration, args.sensor)
    out = Path(args.out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CommandError(f"cannot create {str(out.parent)!r}: {error.strerror or error}") from None
    recording = scenario.simulate(args.seed)
    try:
        recording.save(out)
    except OSError as error:
        raise CommandError(f"cannot write {str(out)!r}: {error.strerror or error}") from None
    print(f"wrote {out} ({recording.steps} steps, {int(recording.collisions.sum())} collisions)")
    return 0


def handle_run(args: argparse.Namespace) -> int:
    """Run a sweep into a results directory and print its headline table."""
    scenarios = chosen_scenarios(args.scenarios, args.duration, args.sensor)
    store = run_passes(
        [(scenarios, split_estimators(args.estimators))],
        args.runs,
        args.seed,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        command=_command(args),
        retry_failed=args.retry_failed,
    )
    summary = store.summary()
    failed = int((summary["status"] == "failed").sum()) if len(summary) else 0
    table = store.aggregate()
    columns = [c for c in _HEADLINE if c in table]
    if len(table) and columns:
        print(table[columns].to_string(index=False, float_format=lambda value: f"{value:.4g}"))
    print(f"{len(summary)} trials in {store.path} ({failed} failed); table: {store.summary_path}")
    return 0


# ---------------------------------------------------------------- bench
def handle_bench(args: argparse.Namespace) -> int:
    """Run the benchmarks, print them and optionally write them as JSON."""
    json_path = Path(args.json) if args.json else None
    if json_path is not None and not json_path.parent.exists():
        raise CommandError(f"--json directory {str(json_path.parent)!r} does not exist")
    try:
        # Imported here so every other command starts without the benchmark's imports.
        bench = importlib.import_module("filter_zoo.comparisons.bench")
    except ImportError as error:
        raise CommandError(
            f"the bench subcommand needs filter_zoo.comparisons.bench, which cannot be imported: {error}"
        ) from None
    results = bench.run_benchmarks(quick=bool(args.quick), repeats=args.repeats)
    print(bench.format_results(results))
    if json_path is not None:
        json_path.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
        print(f"\nwrote {json_path}")
    return 0


# ---------------------------------------------------------------- exercises
def handle_exercises(args: argparse.Namespace) -> int:
    """Compute the assignment's Exercises 1-3 into a results directory (resumable)."""
    from filter_zoo.comparisons.exercises import exercise_settings, run_exercises

    store = run_exercises(args.directory, exercise_settings(quick=args.quick))
    print(f"exercises stored in {store.path}")
    return 0


# ---------------------------------------------------------------- report
def handle_report(args: argparse.Namespace) -> int:
    """Run the default sweep and the exercises (or read DIR), then write the HTML report."""
    from filter_zoo.reports.build import build_report

    out = Path(args.out)
    if args.directory is not None:
        results = Path(args.directory)
        if not results.is_dir():
            raise CommandError(f"results directory {str(results)!r} does not exist")
        chosen = ("runs", "scenarios", "estimators", "budget_trials", "budget_seconds")
        if any(getattr(args, name) is not None for name in chosen):
            raise CommandError(
                "--runs, --scenarios, --estimators and the budget choose a new sweep; they cannot be used with DIR"
            )
    else:
        results = _run_report_sweep(args, out)
    index = build_report(results, out, command=_command(args), allow_plugins=args.allow_plugins)
    print(f"report written to {index}")
    return 0


def _run_report_sweep(args: argparse.Namespace, out: Path) -> Path:
    """Run what ``report`` asks for into ``OUT/results`` (``OUT/results-quick`` for ``--quick``).

    Without ``--runs`` (and without ``--quick``) the run counts are chosen sequentially
    (:mod:`filter_zoo.reports.adaptive`); ``--runs N`` forces N runs everywhere.
    """
    from filter_zoo.comparisons.exercises import exercise_settings, run_exercises
    from filter_zoo.comparisons.runner import make_executor
    from filter_zoo.comparisons.sequential import Budget
    from filter_zoo.reports import adaptive

    sequential = args.runs is None and not args.quick
    if not sequential and (args.budget_trials is not None or args.budget_seconds is not None):
        raise CommandError(
            "--budget-trials and --budget-seconds size the sequential run; they cannot be used with --runs or --quick"
        )
    plan = sweep_plan(args.scenarios, args.estimators, args.runs, args.quick)
    results = out / ("results-quick" if args.quick else "results")
    passes = [(chosen_scenarios(names, plan.duration), split_estimators(text)) for names, text in plan.passes]
    if not sequential:
        run_passes(passes, plan.runs, args.seed, results, workers=args.workers, command=_command(args), announce=True)
        # Fixed counts: an earlier sequential record no longer describes how these runs were chosen.
        (results / adaptive.RECORD_FILE).unlink(missing_ok=True)
    else:
        budget = Budget(
            args.budget_trials if args.budget_trials is not None else adaptive.BUDGET_TRIALS,
            args.budget_seconds if args.budget_seconds is not None else adaptive.BUDGET_SECONDS,
        )
        executor, close = make_executor(args.workers)
        try:
            record = adaptive.run_report_sweep(
                passes,
                args.seed,
                results,
                budget=budget,
                run_first_batch=lambda runs: run_passes(
                    passes, runs, args.seed, results, workers=args.workers, command=_command(args), announce=True
                ),
                executor=executor,
                command=_command(args),
            )
        finally:
            close()
        print(
            f"{PROGRAM}: sequential runs: {len(record.looks)} look(s), stopped: {record.stopped}",
            file=sys.stderr,
            flush=True,
        )
    print(f"{PROGRAM}: running the assignment's exercises into {results}", file=sys.stderr, flush=True)
    run_exercises(results, exercise_settings(quick=args.quick))
    measure_cost_split(results, quick=args.quick)  # the Gaussian filters' step by part, for the cost claim
    print(f"{PROGRAM}: the sweep is in {results}; building the report in {out}", file=sys.stderr, flush=True)
    return results


# ---------------------------------------------------------------- parser
#: Each subcommand's one-line help (in ``filter-zoo --help``) and its description (in its own ``--help``).
_TEXTS = {
    "list": (
        "list scenarios and estimators (plug-ins included)",
        "List built-in scenarios and every registered or installed estimator.",
    ),
    "simulate": (
        "simulate one run of a scenario into a recording (.npz)",
        "Simulate one run of SCENARIO (a built-in name or a .toml file).",
    ),
    "run": (
        "run a Monte Carlo sweep into a results directory",
        "Run every estimator on the same recordings of each SCENARIO, N runs each, into DIR "
        "(resumable: finished trials are skipped). Estimator specs: name, name:key=value, "
        "package.module:Class[:key=value], comma-separated.",
    ),
    "bench": (
        "measure ray casting, filter steps, resampling and the simulator against their targets",
        "Time ray casting (analytic vs PyBullet rayTestBatch), particle-filter steps, resampling schemes, "
        "EKF/UKF steps by measurement model and the closed-loop simulator, side by side in one process.",
    ),
    "exercises": (
        "compute the assignment's Exercises 1-3 into a results directory",
        "Run the assignment's integration, control and particle-filter exercises (seeded) into "
        "DIR/exercises, for `filter-zoo report DIR` to show. Resumable: stored runs are kept and not run again.",
    ),
    "report": (
        "run the default comparison (or read DIR) and write an HTML report",
        "Without DIR: run the default sweep (see --scenarios, --estimators, --runs) and the assignment's "
        "exercises into OUT/results, then write OUT/index.html. Run counts: a first batch of every scenario and "
        "estimator, then runs added only for the scenarios and estimators of undecided part (i) claims "
        "(Bonferroni over a fixed maximum of looks keeps the error rate), within --budget-trials and "
        "--budget-seconds; --runs N forces N runs. With DIR: build the report from that results directory without "
        "running, simulating or importing anything named in it.",
    ),
}


def _subcommand(
    subparsers: argparse._SubParsersAction, name: str, handler: Callable[[argparse.Namespace], int]
) -> argparse.ArgumentParser:
    """Add the subcommand ``name`` (texts from :data:`_TEXTS`), run by ``handler(args) -> int``."""
    help_text, description = _TEXTS[name]
    parser = subparsers.add_parser(name, help=help_text, description=description)
    parser.set_defaults(handler=handler)
    return parser


def _add_world_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=duration, help="override the scenario's duration (s)")
    parser.add_argument("--sensor", choices=("pybullet", "analytic"), help="override the scenario's sensor back end")


def _add_list(subparsers: argparse._SubParsersAction) -> None:
    _subcommand(subparsers, "list", handle_list)


def _add_simulate(subparsers: argparse._SubParsersAction) -> None:
    simulate = _subcommand(subparsers, "simulate", handle_simulate)
    simulate.add_argument("scenario", metavar="SCENARIO", help="built-in name (see `list`) or path to a .toml file")
    simulate.add_argument("--seed", type=seed, default=0, help="seed of the run (default: 0)")
    simulate.add_argument("--out", required=True, help="recording file to write (.npz)")
    _add_world_options(simulate)


def _add_run(subparsers: argparse._SubParsersAction) -> None:
    run = _subcommand(subparsers, "run", handle_run)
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
    _add_world_options(run)


def _add_bench(subparsers: argparse._SubParsersAction) -> None:
    bench = _subcommand(subparsers, "bench", handle_bench)
    bench.add_argument("--quick", action="store_true", help="few repeats and small inputs (a few seconds); same table")
    bench.add_argument("--json", metavar="FILE", help="also write the results as JSON to FILE")
    bench.add_argument("--repeats", type=positive_int, help="timed repeats per figure (default 15; 3 with --quick)")


def _add_exercises(subparsers: argparse._SubParsersAction) -> None:
    exercises = _subcommand(subparsers, "exercises", handle_exercises)
    exercises.add_argument("directory", metavar="DIR", help="results directory (created if missing)")
    exercises.add_argument(
        "--quick",
        action="store_true",
        help="short exercises: Exercise 2 on 2 seeds of 30 s, Exercise 3 on 2 runs of 10 s per setting",
    )


def _add_report(subparsers: argparse._SubParsersAction) -> None:
    report = _subcommand(subparsers, "report", handle_report)
    report.add_argument(
        "directory", nargs="?", help="an existing results directory (from `filter-zoo run` or a previous report)"
    )
    report.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default: {DEFAULT_OUT})")
    report.add_argument(
        "--runs",
        type=positive_int,
        help="force N Monte Carlo runs per scenario and estimator (default: chosen sequentially, see the budget)",
    )
    report.add_argument(
        "--budget-trials",
        type=positive_int,
        help=f"most trials the sequential looks may add ({budget_help()})",
    )
    report.add_argument(
        "--budget-seconds",
        type=duration,
        help=f"wall-clock limit (s) of the sequential sweep (default {BUDGET_SECONDS:g}); a look that would end "
        "past it is shrunk or not started",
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


def build_parser(extend: Callable[[argparse._SubParsersAction], object] | None = None) -> argparse.ArgumentParser:
    """The ``filter-zoo`` parser; ``extend(subparsers)`` may add more subcommands (for embedding and tests)."""
    parser = _Parser(prog=PROGRAM, description="Compare robot state estimators on simulated rangefinder data.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for add in (_add_list, _add_simulate, _add_run, _add_bench, _add_exercises, _add_report, add_log_commands):
        add(subparsers)
    add_world_commands(subparsers)
    if extend is not None:
        extend(subparsers)
    return parser


def main(
    argv: Sequence[str] | None = None, extend: Callable[[argparse._SubParsersAction], object] | None = None
) -> int:
    """Entry point of the ``filter-zoo`` console script; returns the exit status (never raises for user errors).

    User errors print one line on stderr and return 2; an unexpected error
    prints one line and returns 1; Ctrl-C returns 130.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(extend)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return int(exit_.code or 0) if not isinstance(exit_.code, str) else USAGE_ERROR
    args.argv = argv
    try:
        return int(args.handler(args))
    except KeyboardInterrupt:
        print(f"{PROGRAM}: interrupted; finished trials are kept, re-run the same command to resume", file=sys.stderr)
        return 130
    except (CommandError, ValueError, OSError) as error:
        print(f"{PROGRAM}: error: {_one_line(error)}", file=sys.stderr)
        return USAGE_ERROR
    except Exception as error:  # noqa: BLE001 - the promise is one line, never a traceback
        print(f"{PROGRAM}: error: {type(error).__name__}: {_one_line(error)}", file=sys.stderr)
        return 1


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


if __name__ == "__main__":
    sys.exit(main())
