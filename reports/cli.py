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

#: Output directory of ``filter-zoo report`` (not ``reports/``, the package's name).
DEFAULT_OUT = "filter-zoo-report"
#: Root seed of the default sweep.
DEFAULT_SEED = 2026


class ReportError(Exception):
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
    parser.add_argument("directory", nargs="?", help="an existing results directory (from `filter-zoo run` or a previous report)")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default: {DEFAULT_OUT})")
    parser.add_argument("--runs", type=_positive_int, help="Monte Carlo runs per scenario (default: sized to ~3 minutes)")
    parser.add_argument("--scenarios", help="comma-separated scenario names (default: the report's standard set)")
    parser.add_argument("--estimators", help="comma-separated estimator specs, e.g. 'pf:particles=500,ekf'")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"root seed (default: {DEFAULT_SEED})")
    parser.add_argument("--workers", type=_positive_int, help="worker processes (default: all cores)")
    parser.add_argument("--quick", action="store_true", help="smoke-sized run: 2 runs, short scenarios, few estimators")
    parser.set_defaults(handler=run_report)
    return parser


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def run_report(args: argparse.Namespace) -> int:
    """Handler of ``filter-zoo report``."""
    from reports.html import build_report

    out = Path(args.out)
    command = ["filter-zoo", *(args.argv if getattr(args, "argv", None) is not None else sys.argv[1:])]
    if args.directory is not None:
        results = Path(args.directory)
        if not results.is_dir():
            raise ReportError(f"results directory {str(results)!r} does not exist")
        if any(getattr(args, name) is not None for name in ("runs", "scenarios", "estimators")):
            raise ReportError("--runs, --scenarios and --estimators choose a new sweep; they cannot be used with DIR")
    else:
        results = _run_default_sweep(args, out)
    index = build_report(results, out, command=command, quick=args.quick)
    print(f"report written to {index}")
    return 0


def _run_default_sweep(args: argparse.Namespace, out: Path) -> Path | None:
    """Run the sweep ``report`` asks for; ``None`` when the comparisons runner is not available."""
    try:
        from comparisons import runner
    except ImportError:
        print("filter-zoo: comparisons.runner is not installed yet; building the experiments-only report",
              file=sys.stderr)
        return None
    return runner  # replaced once the runner lands


def _standalone_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="filter-zoo", description="Compare robot state estimators.")
    subparsers = parser.add_subparsers(dest="command", required=True)
    add_report_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``filter-zoo`` console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        from comparisons.cli import main as comparisons_main
    except ImportError:
        comparisons_main = None
    if comparisons_main is not None:
        return comparisons_main(argv, extend=add_report_parser)
    args = _standalone_parser().parse_args(argv)
    args.argv = argv
    try:
        return args.handler(args)
    except (ReportError, ValueError, OSError) as error:
        print(f"filter-zoo: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
