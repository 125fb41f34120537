"""``filter-zoo bench``: what the estimators and the simulator cost, measured side by side.

One process, one run, the same inputs for everything that is compared. The
package holds the harness (:mod:`.harness`: sizes, the two-clock timer, the
case registry), the cases (:mod:`.cases`, one function each, with the trivial
linear measurement model in :mod:`.linear`), the targets (:mod:`.targets`) and,
here, the runner and the printed table. The command-line options live in
:mod:`filter_zoo.reports.cli`.

Every figure is the median over repeats after a warm-up, timed with
:func:`time.perf_counter`; fast calls are timed in batches long enough for
the clock's resolution. Each is also taken on this process's CPU time
(:func:`time.process_time`), which leaves out the time spent waiting for a
core: on a machine busy with other work (as a shared CI runner or a
parallel test run makes it), the wall time of a millisecond step is mostly
preemption, and the CPU time is the better guide to what an idle machine
gives. Machine, load average, thread caps and library versions are printed
with the figures; the ratios, comparing runs made moments apart, carry over to
other machines better than the absolute times. Nothing here asserts a time;
the targets are printed as met or missed, on both clocks, for the README.
"""

from __future__ import annotations

import math
import textwrap
from typing import Any

import pandas as pd
from threadpoolctl import threadpool_limits

from filter_zoo.comparisons.bench import cases as _cases  # noqa: F401 - registers the cases
from filter_zoo.comparisons.bench import grid_maps as _grid_maps  # noqa: F401 - registers the grid-map case
from filter_zoo.comparisons.bench import log_import as _log_import  # noqa: F401 - registers the log-import case
from filter_zoo.comparisons.bench import scale as _scale  # noqa: F401 - registers the store-scale and Dask cases
from filter_zoo.comparisons.bench import timing_pass as _timing_pass  # noqa: F401 - registers the timing-pass case
from filter_zoo.comparisons.bench.cases import PARTICLE_COUNTS, RESAMPLING_COUNTS
from filter_zoo.comparisons.bench.harness import CASES, NOT_QUICK, BenchInputs, bench_sizes, tracking_recording
from filter_zoo.comparisons.bench.linear import LINEAR_OFFSET, LinearMeasurement, linear_matrix
from filter_zoo.comparisons.bench.sweeps import SWEEPS
from filter_zoo.comparisons.bench.targets import judge_targets
from filter_zoo.comparisons.environment import machine_info
from filter_zoo.estimators.models.model import Model
from filter_zoo.world.maps.arena import Arena

__all__ = [
    "LIBRARIES",
    "LINEAR_OFFSET",
    "PARTICLE_COUNTS",
    "QUICK_SECTIONS",
    "RESAMPLING_COUNTS",
    "SECTIONS",
    "SWEEPS",
    "LinearMeasurement",
    "format_results",
    "linear_matrix",
    "run_benchmarks",
]

#: Case names, in the order they run and print.
SECTIONS = tuple(CASES)
#: The cases ``--quick`` runs (the others are run by name: ``--case store_scale``).
QUICK_SECTIONS = tuple(name for name in CASES if name not in NOT_QUICK)
#: Libraries whose versions are printed with the figures (distribution names).
LIBRARIES = ("numpy", "scipy", "filterpy", "pybullet", "numba", "pandas", "threadpoolctl")


@threadpool_limits.wrap(limits=1)
def run_benchmarks(quick: bool = False, repeats: int | None = None, cases: list[str] | None = None) -> dict[str, Any]:
    """Run every registered case on one thread and return plain data (JSON-serialisable).

    BLAS and OpenMP pools are limited to one thread, as in every trial of a
    sweep (:func:`filter_zoo.comparisons.sweeps.trials.run_trial`), so the figures are
    one-thread costs and wall and CPU time measure the same work.

    Parameters
    ----------
    quick : bool
        Fewer repeats, rays and simulated seconds (a few seconds in all); the
        same sections, rows and columns.
    repeats : int, optional
        Override the number of timed repeats (and filter steps).
    cases : list of str, optional
        Run only these cases (names of :data:`SECTIONS`); default every one (with ``quick``,
        those of :data:`QUICK_SECTIONS`).

    Returns
    -------
    dict
        ``{"quick", "sizes", "machine", "sections": {name: {"title", "rows": [dict], "summary": dict}},
        "targets": [dict]}``.
    """
    unknown = sorted(set(cases or ()) - set(CASES))
    if unknown:
        raise ValueError(f"case must be one of {', '.join(CASES)}, got {unknown[0]!r}")
    sizes = bench_sizes(quick, repeats)
    inputs = BenchInputs(sizes, Model(arena=Arena()), tracking_recording(10.0 if not quick else 2.0))
    chosen = [name for name in CASES if (name in cases if cases else not (quick and name in NOT_QUICK))]
    sections = {name: CASES[name](inputs) for name in chosen}
    return {
        "quick": bool(quick),
        "sizes": sizes,
        "machine": machine_info(LIBRARIES),
        "sections": sections,
        "targets": judge_targets(sections),
    }


def _format_number(value: float) -> str:
    if not math.isfinite(value) or value == 0:
        return f"{value:g}"
    magnitude = abs(value)
    if magnitude >= 1e6:
        return f"{value:.3e}"
    if magnitude >= 100:
        return f"{value:,.0f}"
    if magnitude >= 1e-3:
        return f"{value:.3g}"
    return f"{value:.2e}"


def format_results(results: dict[str, Any]) -> str:
    """The benchmark as printed: machine, one aligned table per case with its summary, the targets."""
    lines = ["filter-zoo bench" + (" --quick" if results["quick"] else ""), ""]
    machine = results["machine"]
    lines.append(
        f"machine: {machine['cpu']}, {machine['usable_cores']} usable of {machine['logical_cores']} cores, "
        f"load average {machine['load_average_1min']:.2f} (1 min)"
    )
    versions = dict(machine["versions"])
    python = versions.pop("python")
    lines.append(f"  Python {python}; " + ", ".join(f"{name} {version}" for name, version in versions.items()))
    if machine["threads"]:
        lines.append("  threads: " + ", ".join(f"{name} = {value}" for name, value in machine["threads"].items()))
    formatters = {"rays_per_s": _format_number}
    for section in results["sections"].values():
        lines += ["", section["title"]]
        if section["rows"]:
            frame = pd.DataFrame(section["rows"])
            lines.append(frame.to_string(index=False, float_format=_format_number, formatters=formatters))
        summary = "; ".join(f"{key} = {_format_number(value)}" for key, value in section["summary"].items())
        lines += textwrap.wrap(summary, width=118, initial_indent="  ", subsequent_indent="  ")
    if not results["targets"]:
        return "\n".join(lines)
    lines += ["", "Targets"]
    targets = pd.DataFrame(results["targets"])
    for column in ("met", "met_cpu"):
        targets[column] = targets[column].map({True: "met", False: "MISSED"})
    lines.append(targets.to_string(index=False, float_format=_format_number))
    return "\n".join(lines)
