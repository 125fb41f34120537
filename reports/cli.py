"""The ``filter-zoo`` console script: the comparisons CLI plus the ``report`` subcommand.

``filter-zoo report`` runs the default comparison sweep (sized to finish in
about three minutes on a 2-core machine) into ``filter-zoo-report/results``
and writes ``filter-zoo-report/index.html``; ``filter-zoo report DIR`` builds
the report from an existing results directory without running anything.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

# The comparisons CLI's argument types, so both halves of the command line validate alike.
from filter_zoo.comparisons.cli import CommandError, _positive_int, _seed

#: Output directory of ``filter-zoo report`` (not ``reports/``, the package's name).
DEFAULT_OUT = "filter-zoo-report"
#: Root seed of the default sweep.
DEFAULT_SEED = 2026
#: Scenarios of the default sweep: every part (i) question needs one of them.
DEFAULT_SCENARIOS = ("tracking", "global", "kidnapped", "heavy-tailed", "near-cylinder")
#: Estimators of the default sweep (``ekf:truncate=False`` answers the truncation question).
DEFAULT_ESTIMATORS = ("pf-seed", "pf", "amcl", "ekf", "ekf:truncate=False", "ukf", "ckf", "enkf")
#: Extra particle counts run on :data:`FRONTIER_SCENARIO` only, for the cost-accuracy frontier
#: (``pf``'s default of 2000 particles is in the main pass).
FRONTIER_COUNTS = (50, 200, 500, 10000)
FRONTIER_SCENARIO = "tracking"
#: Runs per scenario of the default sweep, sized so ``filter-zoo report`` takes under 3 minutes on 2 cores.
DEFAULT_RUNS = 5
#: The smoke-sized ``--quick`` sweep: 10 s scenarios, 2 runs.
QUICK_SCENARIOS = ("tracking", "global", "heavy-tailed")
QUICK_ESTIMATORS = ("pf-seed", "pf:particle_count=300", "ekf", "ekf:truncate=False")
QUICK_FRONTIER_COUNTS = (100,)
QUICK_RUNS = 2
QUICK_DURATION = 10.0


class SweepPlan:
    """What ``filter-zoo report`` runs: one or more ``(scenarios, estimator specs)`` passes into one store.

    Attributes
    ----------
    passes : list of (tuple of str, str)
        Scenario names and a comma-separated estimator list per pass.
    runs : int
    duration : float or None
        Scenario duration override (``--quick`` only).
    """

    def __init__(self, passes: list[tuple[tuple[str, ...], str]], runs: int, duration: float | None) -> None:
        self.passes = passes
        self.runs = runs
        self.duration = duration


def available_estimators(specs: Sequence[str]) -> list[str]:
    """The specs whose estimator class can be imported (a built-in still being written is left out)."""
    from filter_zoo import estimators

    chosen = []
    for spec in specs:
        try:
            estimators.load(spec.split(":", 1)[0])
        except (ImportError, ValueError):
            print(f"filter-zoo: estimator {spec.split(':', 1)[0]!r} is not available; leaving it out", file=sys.stderr)
            continue
        chosen.append(spec)
    return chosen


def sweep_plan(scenarios: str | None, estimators_text: str | None, runs: int | None, quick: bool) -> SweepPlan:
    """The passes of the sweep for the given ``--scenarios``, ``--estimators``, ``--runs`` and ``--quick``.

    Without ``--estimators`` the default (or quick) estimator set runs on every
    scenario, plus particle filters at :data:`FRONTIER_COUNTS` particles on the
    frontier scenario when it is among the scenarios. With ``--estimators``
    exactly those run, everywhere.
    """
    names = (
        tuple(name.strip() for name in scenarios.split(","))
        if scenarios
        else (QUICK_SCENARIOS if quick else DEFAULT_SCENARIOS)
    )
    if any(not name for name in names):
        raise ReportError(f"--scenarios has an empty name: {scenarios!r}")
    runs = runs or (QUICK_RUNS if quick else DEFAULT_RUNS)
    duration = QUICK_DURATION if quick else None
    if estimators_text:
        return SweepPlan([(names, estimators_text)], runs, duration)
    passes = [(names, ",".join(available_estimators(QUICK_ESTIMATORS if quick else DEFAULT_ESTIMATORS)))]
    frontier = QUICK_FRONTIER_COUNTS if quick else FRONTIER_COUNTS
    if FRONTIER_SCENARIO in names and frontier:
        passes.append(((FRONTIER_SCENARIO,), ",".join(f"pf:particle_count={count}" for count in frontier)))
    return SweepPlan(passes, runs, duration)


class ReportError(CommandError):
    """A user error in the report command: printed as one line, exit status 2."""


def add_report_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``report`` to a ``filter-zoo`` sub-command parser (the comparisons CLI's ``extend`` hook)."""
    parser = subparsers.add_parser(
        "report",
        help="run the default comparison (or read DIR) and write an HTML report",
        description=(
            "Without DIR: run the default sweep (see --scenarios, --estimators, --runs) into OUT/results, then write "
            "OUT/index.html. With DIR: build the report from that results directory without re-running anything."
        ),
    )
    parser.add_argument(
        "directory", nargs="?", help="an existing results directory (from `filter-zoo run` or a previous report)"
    )
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default: {DEFAULT_OUT})")
    parser.add_argument(
        "--runs", type=_positive_int, help="Monte Carlo runs per scenario (default: sized to ~3 minutes)"
    )
    parser.add_argument("--scenarios", help="comma-separated scenario names (default: the report's standard set)")
    parser.add_argument("--estimators", help="comma-separated estimator specs, e.g. 'pf:particle_count=500,ekf'")
    parser.add_argument("--seed", type=_seed, default=DEFAULT_SEED, help=f"root seed (default: {DEFAULT_SEED})")
    parser.add_argument("--workers", type=_positive_int, help="worker processes (default: all cores)")
    parser.add_argument("--quick", action="store_true", help="smoke-sized run: 2 runs, short scenarios, few estimators")
    parser.set_defaults(handler=run_report)
    return parser


def run_report(args: argparse.Namespace) -> int:
    """Handler of ``filter-zoo report``."""
    from filter_zoo.reports.html import build_report

    out = Path(args.out)
    if args.directory is not None:
        results = Path(args.directory)
        if not results.is_dir():
            raise ReportError(f"results directory {str(results)!r} does not exist")
        if any(getattr(args, name) is not None for name in ("runs", "scenarios", "estimators")):
            raise ReportError("--runs, --scenarios and --estimators choose a new sweep; they cannot be used with DIR")
    else:
        results = _run_default_sweep(args, out)
    index = build_report(results, out, command=_command(args), quick=args.quick)
    print(f"report written to {index}")
    return 0


def _command(args: argparse.Namespace) -> list[str]:
    """The command line as typed (the comparisons CLI stores ``argv`` on ``args``)."""
    return ["filter-zoo", *(args.argv if getattr(args, "argv", None) is not None else sys.argv[1:])]


def _run_default_sweep(args: argparse.Namespace, out: Path) -> Path:
    """Run the sweep ``report`` asks for into ``OUT/results`` (``OUT/results-quick`` for ``--quick``)."""
    from filter_zoo.comparisons.cli import split_estimators
    from filter_zoo.comparisons.runner import make_executor, run_sweep
    from filter_zoo.comparisons.scenarios import get_scenario

    plan = sweep_plan(args.scenarios, args.estimators, args.runs, args.quick)
    results = out / ("results-quick" if args.quick else "results")
    passes = []
    for scenario_names, estimator_text in plan.passes:
        scenarios = [get_scenario(name) for name in scenario_names]
        if plan.duration is not None:
            scenarios = [scenario.with_duration(plan.duration) for scenario in scenarios]
        configs = split_estimators(estimator_text)
        for config in configs:
            for scenario in scenarios:
                config.build(scenario.model())  # unknown names or parameters fail before any work
        passes.append((scenario_names, scenarios, configs))
    trials = 0
    # One worker pool for every pass: starting spawned workers (imports, JIT) costs seconds each time.
    executor, close = make_executor(args.workers)
    try:
        for scenario_names, scenarios, configs in passes:
            trials += len(scenarios) * len(configs) * plan.runs
            print(
                f"filter-zoo: running {', '.join(scenario_names)} x {len(configs)} estimators x {plan.runs} runs "
                f"into {results}",
                file=sys.stderr,
                flush=True,
            )
            run_sweep(scenarios, configs, plan.runs, args.seed, results, executor=executor, command=_command(args))
    finally:
        close()
    print(
        f"filter-zoo: all {trials} trials of the sweep are in {results}; building the report in {out}",
        file=sys.stderr,
        flush=True,
    )
    return results


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``filter-zoo`` console script; returns the exit status.

    The comparisons CLI (``list``, ``simulate``, ``run``, ``bench``) with the
    ``report`` subcommand added; its error handling prints user errors as one
    line (exit status 2) and never a traceback.
    """
    from filter_zoo.comparisons.cli import main as comparisons_main

    return comparisons_main(argv, extend=add_report_parser)


if __name__ == "__main__":
    sys.exit(main())
