"""The pieces every ``filter-zoo`` subcommand shares: argument types, estimator and scenario arguments, errors.

Argument types (:func:`argument_type`, :data:`positive_int`, :data:`seed`,
:data:`duration`) reject bad text with a message naming the requirement;
:func:`add_subcommand` adds one subcommand with its texts and handler.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from filter_zoo.comparisons.scenarios import Scenario, get_scenario

PROGRAM = "filter-zoo"
#: Exit status of a user error.
USAGE_ERROR = 2

#: What a subcommand runs: ``handler(args) -> exit status``.
Handler = Callable[[argparse.Namespace], int]


class CommandError(Exception):
    """A user error: printed as one line, exit status 2."""


#: A number as users type it (``-1``, ``-.5``, ``-1e1``, ``-1E-3``), and comma lists of them (``-0.1,0,0``).
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
NEGATIVE_NUMBERS = re.compile(rf"^-(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?:,\s*{_NUMBER})*$")


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line and that reads negative numbers as values.

    argparse takes ``-1e1`` or ``-0.1,0,0`` for an option, because its own
    pattern knows only ``-1`` and ``-1.5``; :data:`NEGATIVE_NUMBERS` knows
    scientific notation and comma lists too (no ``filter-zoo`` option looks like a number).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBERS

    def error(self, message: str) -> NoReturn:
        # One line instead of usage + message; --help still prints the usage.
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message} (see --help)\n")


def add_subcommand(
    subparsers: argparse._SubParsersAction, name: str, help_text: str, description: str, handler: Handler
) -> argparse.ArgumentParser:
    """Add the subcommand ``name`` (one-line ``help_text`` and its own ``--help`` ``description``) run by ``handler``."""
    parser = subparsers.add_parser(name, help=help_text, description=description)
    parser.set_defaults(handler=handler)
    return parser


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


def add_world_options(parser: argparse.ArgumentParser) -> None:
    """``--duration`` and ``--ray-caster``: the overrides :func:`chosen_scenarios` applies."""
    parser.add_argument("--duration", type=duration, help="override the scenario's duration (s)")
    parser.add_argument(
        "--ray-caster",
        "--sensor",  # the option's name before 0.3
        dest="ray_caster",
        choices=("pybullet", "analytic"),
        help="override where the simulator's true ranges come from (PyBullet's rayTestBatch or the analytic caster)",
    )


# ---------------------------------------------------------------- estimators, scenarios, the command line
def chosen_scenarios(names: Sequence[str], duration: float | None, ray_caster: str | None = None) -> list[Scenario]:
    """The named scenarios (built-in or ``.toml``) with the duration and ray-caster overrides applied."""
    chosen = []
    for name in names:
        scenario = get_scenario(name)
        if duration is not None:
            scenario = scenario.with_duration(duration)
        if ray_caster is not None:
            scenario = dataclasses.replace(scenario, ray_caster=ray_caster)
        chosen.append(scenario)
    return chosen


def command_line(args: argparse.Namespace) -> list[str]:
    """The command line as typed (:func:`~filter_zoo.reports.cli.main` stores ``argv`` on ``args``)."""
    return [PROGRAM, *(args.argv if getattr(args, "argv", None) is not None else sys.argv[1:])]
