"""The ``filter-zoo`` command line: ``list``, ``simulate``, ``run``, ``bench``, ``exercises``, ``report``, ``import``, ``export``.

One handler per subcommand (``handle_<name>(args) -> int``). This module holds
the parser, the dispatch (:func:`main`) and the small subcommands; the
argument types and shared pieces are in :mod:`filter_zoo.reports.cli.arguments`,
``run``, ``exercises`` and ``report`` (which run their sweeps through one
function, :func:`~filter_zoo.reports.cli.sweep_commands.run_passes`) in
:mod:`filter_zoo.reports.cli.sweep_commands`, ``import``/``export`` in
:mod:`filter_zoo.reports.cli.log_commands` and ``map-from-scene`` in
:mod:`filter_zoo.reports.cli.map_commands`.

Estimators are given as ``name`` or ``name:key=value:key=value`` (values are
Python literals, else strings), ``package.module:ClassName`` and
``package.module:ClassName:key=value`` also work; several are separated by
commas (``--estimators pf:particle_count=2000,ekf``; a comma followed by
``key=value`` continues the previous estimator's parameters). Results are
filed under labels such as ``pf[particle_count=2000]``.

``filter-zoo report`` runs the default comparison sweep (a first batch, then
runs added only where a part (i) claim is undecided, within a budget of trials
and wall clock: :mod:`filter_zoo.comparisons.judging.report_sweep`) and the assignment's
exercises into ``filter-zoo-report/results`` and writes
``filter-zoo-report/index.html``; ``filter-zoo report DIR`` builds the report
from an existing results directory without running, simulating or importing
anything named in it (``--allow-plugins`` permits importing plug-ins).

Errors (unknown names, bad parameters, unwritable directories, bad scenario
files) print one line on stderr and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from filter_zoo import estimators
from filter_zoo.comparisons.scenarios import list_scenarios
from filter_zoo.estimators.parameters import ParameterWarning
from filter_zoo.reports.cli.arguments import (
    PROGRAM,
    USAGE_ERROR,
    CommandError,
    Parser,
    add_subcommand,
    add_world_options,
    chosen_scenarios,
    positive_int,
    seed,
)
from filter_zoo.reports.cli.log_commands import add_log_commands
from filter_zoo.reports.cli.map_commands import add_map_commands
from filter_zoo.reports.cli.sweep_commands import (
    add_exercises,
    add_report,
    add_run,
)


# ---------------------------------------------------------------- list, simulate, bench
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
    from filter_zoo.comparisons.sweeps.request import check_scenario

    (scenario,) = chosen_scenarios([args.scenario], args.duration, args.ray_caster)
    check_scenario(scenario)  # what `run` refuses, `simulate` refuses too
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
    "bench": (
        "measure ray casting, filter steps, resampling and the simulator against their targets",
        "Time ray casting (analytic vs PyBullet rayTestBatch), particle-filter steps, resampling schemes, "
        "EKF/UKF steps by measurement model and the closed-loop simulator, side by side in one process.",
    ),
}


def _add_list(subparsers: argparse._SubParsersAction) -> None:
    add_subcommand(subparsers, "list", *_TEXTS["list"], handle_list)


def _add_simulate(subparsers: argparse._SubParsersAction) -> None:
    simulate = add_subcommand(subparsers, "simulate", *_TEXTS["simulate"], handle_simulate)
    simulate.add_argument("scenario", metavar="SCENARIO", help="built-in name (see `list`) or path to a .toml file")
    simulate.add_argument("--seed", type=seed, default=0, help="seed of the run (default: 0)")
    simulate.add_argument("--out", required=True, help="recording file to write (.npz)")
    add_world_options(simulate)


def _add_bench(subparsers: argparse._SubParsersAction) -> None:
    bench = add_subcommand(subparsers, "bench", *_TEXTS["bench"], handle_bench)
    bench.add_argument("--quick", action="store_true", help="few repeats and small inputs (a few seconds); same table")
    bench.add_argument("--json", metavar="FILE", help="also write the results as JSON to FILE")
    bench.add_argument("--repeats", type=positive_int, help="timed repeats per figure (default 15; 3 with --quick)")


def build_parser(extend: Callable[[argparse._SubParsersAction], object] | None = None) -> argparse.ArgumentParser:
    """The ``filter-zoo`` parser; ``extend(subparsers)`` may add more subcommands (for embedding and tests)."""
    parser = Parser(prog=PROGRAM, description="Compare robot state estimators on simulated rangefinder data.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)
    for add in (_add_list, _add_simulate, add_run, _add_bench, add_exercises, add_report, add_log_commands):
        add(subparsers)
    add_map_commands(subparsers)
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
        with warnings.catch_warnings():
            warnings.simplefilter("always", ParameterWarning)
            warnings.showwarning = _show_warning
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


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """Parameter warnings as one line (``filter-zoo: warning: ...``); others as Python shows them."""
    if issubclass(category, ParameterWarning):
        print(f"{PROGRAM}: warning: {_one_line(Exception(str(message)))}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__
