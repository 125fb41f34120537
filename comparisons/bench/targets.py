"""The performance targets ``filter-zoo bench`` reports as met or missed, on both clocks.

Each :class:`Target` names the case it reads and how to read the figure on
each clock from that case's result; a new target is one more entry in
:data:`TARGETS`. Nothing asserts a target: they are printed for the README.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

Reader = Callable[[Mapping[str, Any]], float]


def summary(key: str) -> Reader:
    """Read ``key`` of a case's summary."""
    return lambda case: float(case["summary"][key])


def first_row(column: str) -> Reader:
    """Read ``column`` of a case's first row."""
    return lambda case: float(case["rows"][0][column])


def row_named(prefix: str, column: str) -> Reader:
    """Read ``column`` of the case's row whose ``caster`` label starts with ``prefix``."""

    def read(case: Mapping[str, Any]) -> float:
        (row,) = (row for row in case["rows"] if str(row["caster"]).startswith(prefix))
        return float(row[column])

    return read


@dataclass(frozen=True)
class Target:
    """One target: ``wall(case) <relation> bound`` (and the same on CPU time with ``cpu``)."""

    name: str
    case: str
    wall: Reader
    cpu: Reader
    relation: str
    bound: float

    def judge(self, cases: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
        """The row of the targets table for these case results."""
        wall, cpu = self.wall(cases[self.case]), self.cpu(cases[self.case])
        return {
            "target": self.name,
            "bound": f"{self.relation} {self.bound:g}",
            "measured": wall,
            "met": self.met(wall),
            "measured_cpu": cpu,
            "met_cpu": self.met(cpu),
        }

    def met(self, value: float) -> bool:
        """Whether ``value`` meets the bound."""
        return bool(value >= self.bound if self.relation == ">=" else value <= self.bound)


def _same_on_both_clocks(name: str, case: str, key: str, relation: str, bound: float) -> Target:
    return Target(name, case, summary(key), summary(f"{key}_cpu"), relation, bound)


TARGETS: tuple[Target, ...] = (
    _same_on_both_clocks("import of a 10-minute 360-beam log (s)", "log_import", "ten_minute_import_s", "<=", 10.0),
    _same_on_both_clocks("import of the shipped CARMEN log (s)", "log_import", "shipped_log_import_s", "<=", 2.0),
    Target(
        "ray casting rays/s (one thread)", "ray_casting", first_row("rays_per_s"), summary("rays_per_cpu_s"), ">=", 25e6
    ),
    Target(
        "ray casting speed-up vs rayTestBatch", "ray_casting", summary("speedup"), summary("speedup_cpu"), ">=", 50.0
    ),
    Target(
        "ray casting max |wall difference| vs Bullet (m)",
        "ray_casting",
        summary("max_wall_difference_m"),
        summary("max_wall_difference_m"),
        "<=",
        1e-9,
    ),
    Target(
        "pf step at 10k particles (ms)",
        "particle_filter",
        summary("step_10k_ms"),
        summary("step_10k_cpu_ms"),
        "<=",
        1.5,
    ),
    _same_on_both_clocks("pf step growth 10k -> 100k", "particle_filter", "growth_100k_over_10k", "<=", 11.0),
    _same_on_both_clocks("systematic vs rng.choice at 10k", "resampling", "systematic_speedup_10000", ">=", 3.0),
    _same_on_both_clocks("systematic vs rng.choice at 1M", "resampling", "systematic_speedup_1000000", ">=", 8.0),
    *(
        _same_on_both_clocks(
            f"{kind} ray-cast / linear model, same estimator",
            "gaussian_filters",
            f"{kind}_ray_cast_over_linear_model",
            "<=",
            1.5,
        )
        for kind in ("ekf", "ukf")
    ),
    *(
        _same_on_both_clocks(
            f"{kind} ray-cast model / bare filterpy linear",
            "gaussian_filters",
            f"{kind}_ray_cast_over_bare_filterpy",
            "<=",
            bound,
        )
        for kind, bound in (("ekf", 1.5), ("ukf", 1.2))
    ),
    # The CPU figure of a speed-up is what two idle cores could give at most (see the sweep case).
    _same_on_both_clocks("72-trial sweep, 2 workers / 1 worker", "sweep_scaling", "speedup_72", ">=", 1.8),
    _same_on_both_clocks("16-trial sweep, 2 workers / 1 worker", "sweep_scaling", "speedup_16", ">=", 1.5),
    # Throughput targets on 2 workers (their derivation is in the changelog).
    _same_on_both_clocks(
        "72-trial sweep trials per minute, 2 workers", "sweep_scaling", "trials_per_min_72", ">=", 312.0
    ),
    _same_on_both_clocks(
        "default report's sweep trials per minute, 2 workers",
        "sweep_scaling",
        "trials_per_min_default_report",
        ">=",
        478.0,
    ),
    # The grid casters on the office grid (400 x 400 at 5 cm, 3.5 m, particle-filter pattern, one thread).
    *(
        target
        for caster, label in (
            ("OccupancyGrid.cast", "exact grid caster"),
            ("GridLookupTable.cast", "grid lookup table"),
        )
        for target in (
            Target(
                f"{label} rays/s, office grid (one thread)",
                "grid_maps",
                row_named(caster, "rays_per_s"),
                row_named(caster, "rays_per_cpu_s"),
                ">=",
                25e6,
            ),
            Target(
                f"{label} speed-up vs rayTestBatch, same grid",
                "grid_maps",
                row_named(caster, "speedup_vs_rayTestBatch"),
                row_named(caster, "speedup_vs_rayTestBatch_cpu"),
                ">=",
                50.0,
            ),
        )
    ),
)


def judge_targets(cases: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Every target whose case ran, against the measured figures."""
    return [target.judge(cases) for target in TARGETS if target.case in cases]
