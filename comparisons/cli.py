"""The comparisons command line: ``list``, ``simulate``, ``run`` and ``bench``.

The console script ``filter-zoo`` is :func:`filter_zoo.reports.cli.main`, which calls
:func:`main` here with ``extend`` adding its ``report`` subcommand; each
subcommand's parser sets ``handler(args) -> int``.

Estimators are given as ``name`` or ``name:key=value:key=value`` (values are
Python literals, else strings), ``package.module:ClassName`` and
``package.module:ClassName:key=value`` also work; several are separated by
commas (``--estimators pf:particle_count=2000,ekf``; a comma followed by
``key=value`` continues the previous estimator's parameters). Results are
filed under labels such as ``pf[particle_count=2000]``.

Errors (unknown names, bad parameters, unwritable directories, bad scenario
files) print one line on stderr and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from filter_zoo import estimators
from filter_zoo.comparisons.scenarios import Scenario, get_scenario, list_scenarios
from filter_zoo.comparisons.trials import EstimatorConfig

PROGRAM = "filter-zoo"
#: Exit status of a user error.
USAGE_ERROR = 2


class CommandError(Exception):
    """A user error: printed as one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        # One line instead of usage + message; --help still prints the usage.
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message} (see --help)\n")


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


def _scenarios(names: Sequence[str], duration: float | None, sensor: str | None) -> list[Scenario]:
    chosen = []
    for name in names:
        scenario = get_scenario(name)
        if duration is not None:
            scenario = scenario.with_duration(duration)
        if sensor is not None:
            scenario = dataclasses.replace(scenario, sensor=sensor)
        chosen.append(scenario)
    return chosen


def _check_estimators(configs: Sequence[EstimatorConfig], scenarios: Sequence[Scenario]) -> None:
    for config in configs:
        for scenario in scenarios:
            config.build(scenario.model())


# ---------------------------------------------------------------- handlers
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
    (scenario,) = _scenarios([args.scenario], args.duration, args.sensor)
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
    """Run a sweep into a results directory."""
    from filter_zoo.comparisons.runner import run_sweep

    scenarios = _scenarios(args.scenarios, args.duration, args.sensor)
    configs = split_estimators(args.estimators)
    _check_estimators(configs, scenarios)
    command = [PROGRAM, *args.argv] if getattr(args, "argv", None) is not None else None
    store = run_sweep(
        scenarios,
        configs,
        args.runs,
        args.seed,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        command=command,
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


def handle_bench(args: argparse.Namespace) -> int:
    """Delegate to :mod:`filter_zoo.comparisons.bench`."""
    return args.bench_run(args)


# ---------------------------------------------------------------- parser
def _argument_type(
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


_positive_int = _argument_type(int, lambda value: value >= 1, "a positive integer")
_seed = _argument_type(int, lambda value: value >= 0, "an integer >= 0")
_duration = _argument_type(float, lambda value: 0 < value < float("inf"), "a finite number of seconds > 0")


def _add_world_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=_duration, help="override the scenario's duration (s)")
    parser.add_argument("--sensor", choices=("pybullet", "analytic"), help="override the scenario's sensor back end")


def _add_bench(subparsers: argparse._SubParsersAction, load: bool) -> None:
    if not load:
        # Not asked for: keep every other command's start-up free of the benchmark's imports.
        parser = subparsers.add_parser(
            "bench", help="measure ray casting, filter steps, resampling and the simulator against the issue-7 targets"
        )
        parser.set_defaults(handler=lambda args: USAGE_ERROR)
        return
    try:
        # Imported lazily, and through sys.modules, so a checkout without it still has every other command.
        bench = importlib.import_module("filter_zoo.comparisons.bench")
    except ImportError:
        bench = None
    parser = subparsers.add_parser(
        "bench",
        help="measure ray casting, filter steps, resampling and the simulator against the issue-7 targets",
        description="Benchmark estimator step costs."
        if bench is not None
        else "filter_zoo.comparisons.bench is not installed.",
    )
    if bench is None:

        def missing(args: argparse.Namespace) -> int:
            raise CommandError(
                "the bench subcommand needs comparisons/bench.py, which is not installed in this checkout"
            )

        parser.set_defaults(handler=missing)
        return
    bench.configure_parser(parser)
    parser.set_defaults(handler=handle_bench, bench_run=bench.run)


def build_parser(
    extend: Callable[[argparse._SubParsersAction], object] | None = None, *, load_bench: bool = True
) -> argparse.ArgumentParser:
    """The ``filter-zoo`` parser; ``extend(subparsers)`` may add more subcommands.

    ``load_bench=False`` leaves :mod:`filter_zoo.comparisons.bench` unimported (its options then
    are not parsed); :func:`main` loads it only for the ``bench`` command.
    """
    parser = _Parser(prog=PROGRAM, description="Compare robot state estimators on simulated rangefinder data.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    listing = subparsers.add_parser(
        "list",
        help="list scenarios and estimators (plug-ins included)",
        description="List built-in scenarios and every registered or installed estimator.",
    )
    listing.set_defaults(handler=handle_list)

    simulate = subparsers.add_parser(
        "simulate",
        help="simulate one run of a scenario into a recording (.npz)",
        description="Simulate one run of SCENARIO (a built-in name or a .toml file).",
    )
    simulate.add_argument("scenario", metavar="SCENARIO", help="built-in name (see `list`) or path to a .toml file")
    simulate.add_argument("--seed", type=_seed, default=0, help="seed of the run (default: 0)")
    simulate.add_argument("--out", required=True, help="recording file to write (.npz)")
    _add_world_options(simulate)
    simulate.set_defaults(handler=handle_simulate)

    run = subparsers.add_parser(
        "run",
        help="run a Monte Carlo sweep into a results directory",
        description=(
            "Run every estimator on the same recordings of each SCENARIO, N runs each, into DIR "
            "(resumable: finished trials are skipped). Estimator specs: name, name:key=value, "
            "package.module:Class[:key=value], comma-separated."
        ),
    )
    run.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="built-in names or .toml files")
    run.add_argument(
        "--estimators", required=True, help="comma-separated estimator specs, e.g. 'pf:particle_count=2000,ekf'"
    )
    run.add_argument("--runs", type=_positive_int, default=10, help="runs per scenario (default: 10)")
    run.add_argument("--seed", type=_seed, default=0, help="root seed (default: 0)")
    run.add_argument("--out", required=True, metavar="DIR", help="results directory")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, help="local worker processes (default: all cores; 1 = serial)")
    where.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address, e.g. tcp://host:8786")
    run.add_argument("--retry-failed", action="store_true", help="run trials stored as failed again")
    _add_world_options(run)
    run.set_defaults(handler=handle_run)

    _add_bench(subparsers, load_bench)
    if extend is not None:
        extend(subparsers)
    return parser


def main(
    argv: Sequence[str] | None = None, extend: Callable[[argparse._SubParsersAction], object] | None = None
) -> int:
    """Run the command line; returns the exit status (never raises for user errors)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    positional = [token for token in argv if not token.startswith("-")]
    parser = build_parser(extend, load_bench=bool(positional) and positional[0] == "bench")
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
