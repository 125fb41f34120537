"""What a sweep is asked to run: its passes, checked before any work, and the record it keeps.

A sweep is one or more :class:`SweepPass` es (scenarios x estimators x runs)
into one results directory. :func:`checked_sweep` refuses a bad request
before anything runs or is written; :func:`merged_config` is the
``sweep.json`` the directory keeps (seed, definitions, spawn keys, command,
versions), refusing a request that would mix results of another seed or of
another definition under the same name.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from filter_zoo.comparisons.environment import package_versions
from filter_zoo.comparisons.scenarios import Scenario
from filter_zoo.comparisons.store import ResultsStore, dumps, file_name
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.comparisons.sweeps.workers import ESTIMATOR_STREAM, WORLD_STREAM, estimator_tags, stable_key
from filter_zoo.world.kinematics import unicycle_jacobians
from filter_zoo.world.simulation import MAX_STEPS

#: Most runs per scenario a sweep accepts: each run stores a recording and one trial file per estimator
#: (tens to a few hundred kB each for the built-in 60 s scenarios), so 100 000 runs of one estimator
#: already take tens of GB.
MAX_RUNS = 100_000


@dataclasses.dataclass(frozen=True)
class SweepPass:
    """One pass of a sweep: every estimator on every scenario, runs ``0 .. runs - 1`` of each.

    Attributes
    ----------
    scenarios : sequence of Scenario
        Distinct names.
    estimators : sequence of EstimatorConfig
        Distinct labels.
    runs : int
        Runs per scenario, in ``[1, MAX_RUNS]``.
    """

    scenarios: Sequence[Scenario]
    estimators: Sequence[EstimatorConfig]
    runs: int


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A checked request (:func:`checked_sweep`): its passes, root seed and the command line to record."""

    passes: tuple[SweepPass, ...]
    root_seed: int
    command: Sequence[str] | None
    #: Each scenario's definition as ``sweep.json`` stores it, by name.
    definitions: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def scenarios(self) -> list[Scenario]:
        """Every pass's scenarios, each name once, in order of first appearance."""
        return list(
            {scenario.name: scenario for sweep_pass in self.passes for scenario in sweep_pass.scenarios}.values()
        )

    @property
    def estimators(self) -> list[EstimatorConfig]:
        """Every pass's estimators, each label once, in order of first appearance."""
        return list({e.label: e for sweep_pass in self.passes for e in sweep_pass.estimators}.values())

    @property
    def runs(self) -> int:
        """The most runs of any pass."""
        return max(sweep_pass.runs for sweep_pass in self.passes)


def checked_sweep(passes: Sequence[SweepPass], root_seed: int, command: Sequence[str] | None = None) -> Sweep:
    """``passes`` checked before any work: counts, names, and every estimator built on its scenarios' model.

    One estimator under two spellings (defaults given or not, parameters
    reordered) has one label and runs once. A scenario name or an estimator
    label in two passes must mean the same scenario or the same estimator.

    Raises
    ------
    ValueError
        Naming the field and the value.
    """
    if not passes:
        raise ValueError("a sweep needs at least one pass")
    for sweep_pass in passes:
        runs = sweep_pass.runs
        if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or not 1 <= runs <= MAX_RUNS:
            raise ValueError(f"runs must be an integer in [1, {MAX_RUNS}], got {runs!r}")
    if isinstance(root_seed, bool) or not isinstance(root_seed, (int, np.integer)) or root_seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {root_seed!r}")
    checked = []
    scenarios: dict[str, Any] = {}
    estimators: dict[str, str] = {}
    for sweep_pass in passes:
        if not sweep_pass.scenarios:
            raise ValueError("scenarios must name at least one scenario")
        if not sweep_pass.estimators:
            raise ValueError("estimators must name at least one estimator")
        # Explicitly different labels of one spec are kept apart on purpose.
        unique: dict[tuple[str, str], EstimatorConfig] = {}
        for estimator in sweep_pass.estimators:
            unique.setdefault((estimator.spec, estimator.label), estimator)
        labels = [estimator.label for estimator in unique.values()]
        duplicated = sorted({label for label in labels if labels.count(label) > 1})
        if duplicated:
            raise ValueError(f"estimator labels must be distinct, got {duplicated[0]!r} more than once")
        names = [scenario.name for scenario in sweep_pass.scenarios]
        if len(set(names)) != len(names):
            raise ValueError(f"scenario names must be distinct, got {names}")
        for scenario in sweep_pass.scenarios:
            definition = _plain(scenario.to_dict())
            if scenarios.setdefault(scenario.name, definition) != definition:
                raise ValueError(f"scenario {scenario.name!r} is defined differently in two passes of one sweep")
            check_scenario(scenario)
            model = scenario.model()
            for estimator in unique.values():
                estimator.check(model)
        for estimator in unique.values():
            if estimators.setdefault(estimator.label, estimator.spec) != estimator.spec:
                raise ValueError(f"estimator label {estimator.label!r} has other parameters in two passes of one sweep")
        checked.append(SweepPass(list(sweep_pass.scenarios), list(unique.values()), int(sweep_pass.runs)))
    return Sweep(tuple(checked), int(root_seed), command, scenarios)


def merged_config(store: ResultsStore, sweep: Sweep) -> dict[str, Any]:
    """The ``sweep.json`` record of ``store`` with ``sweep`` added (refusing another seed or definition)."""
    scenarios, estimators, runs, root_seed, command = (
        sweep.scenarios,
        sweep.estimators,
        sweep.runs,
        sweep.root_seed,
        sweep.command,
    )
    existing = store.config()
    if existing and existing.get("root_seed") != root_seed:
        raise ValueError(
            f"results in {str(store.path)!r} were made with seed {existing.get('root_seed')}, not {root_seed}; "
            "use the same seed or another output directory"
        )
    stored_scenarios = dict(existing.get("scenarios", {}))
    for scenario in scenarios:
        tables = sweep.definitions.get(scenario.name) or _plain(scenario.to_dict())
        if scenario.name in stored_scenarios and stored_scenarios[scenario.name] != tables:
            raise ValueError(
                f"scenario {scenario.name!r} in {str(store.path)!r} was defined differently; "
                "rename it or use another output directory"
            )
        stored_scenarios[scenario.name] = tables
    stored_estimators = dict(existing.get("estimators", {}))
    for estimator in estimators:
        entry = _plain({**estimator.to_dict(), "tags": estimator_tags(estimator.name)})
        stored = stored_estimators.get(estimator.label)
        if stored is not None and stored.get("spec", stored) != entry["spec"]:
            raise ValueError(f"estimator label {estimator.label!r} in {str(store.path)!r} had other parameters")
        # The first spelling stays on record; another spelling of the same spec is the same estimator.
        # Fields an older record lacks (its tags) are filled in.
        stored_estimators[estimator.label] = {**entry, **(stored or {})}
    folded: dict[str, str] = {}
    for label in stored_estimators:
        # Distinct names can still be one folder on a case-insensitive file system (macOS, Windows).
        other = folded.setdefault(file_name(label).casefold(), label)
        if other != label:
            raise ValueError(
                f"estimator labels {other!r} and {label!r} differ only in case, so their result folders in "
                f"{str(store.path)!r} would be one on a case-insensitive file system; rename one"
            )
    return {
        "format": 1,
        "root_seed": root_seed,
        "runs": max(int(runs), int(existing.get("runs", 0))),
        "scenarios": stored_scenarios,
        "estimators": stored_estimators,
        "spawn_keys": {
            "world": [WORLD_STREAM, "key(scenario)", "run"],
            "estimator": [ESTIMATOR_STREAM, "key(scenario)", "run", "key(label)"],
            "key": "first 4 bytes of sha256(name.encode('utf-8')), big-endian",
            "scenario_keys": {name: stable_key(name) for name in stored_scenarios},
            "estimator_keys": {label: stable_key(label) for label in stored_estimators},
        },
        "command": list(command) if command is not None else list(sys.argv),
        "versions": package_versions(),
    }


def _plain(data: Any) -> Any:
    """What JSON would give back (so a stored and a fresh configuration compare equal)."""
    return json.loads(dumps(data))


def check_scenario(scenario: Scenario) -> None:
    """Refuse, before any work, a scenario whose runs cannot succeed.

    Checks what :func:`filter_zoo.world.simulation.simulate` would refuse on
    every run (a fixed start or kidnap pose that is not valid in the arena, a
    Gaussian start with no valid pose within its draw's attempts,
    more than :data:`~filter_zoo.world.simulation.MAX_STEPS` steps) and a
    controller whose commands overflow the bound's arithmetic (the process
    noise ``G M G^T`` at its top speed and turn rate, summed over the run,
    must be finite).

    Raises
    ------
    ValueError
        Naming the scenario, the field and the value.
    """
    where = f"scenario {scenario.name!r}"
    steps = int(math.floor(scenario.duration / scenario.dt + 1e-9))
    if steps > MAX_STEPS:
        raise ValueError(
            f"{where}: duration must be at most {MAX_STEPS} control periods ({MAX_STEPS * scenario.dt:g} s "
            f"at dt={scenario.dt}), got {scenario.duration!r}"
        )
    try:
        # A fixed start is checked exactly; a Gaussian one must give a valid pose within the draw's attempts.
        scenario.start.draw(scenario.arena, np.random.default_rng(0))
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    if scenario.kidnap_pose is not None and not scenario.arena.is_valid(np.array(scenario.kidnap_pose)):
        raise ValueError(f"{where}: kidnap_pose {scenario.kidnap_pose} is outside the walls or inside an obstacle")
    for speed_key, turn_key in (("u", "w"), ("u_max", "w_max")):
        if hasattr(scenario.controller, speed_key):
            u, w = float(getattr(scenario.controller, speed_key)), float(getattr(scenario.controller, turn_key))
            try:
                with np.errstate(all="ignore"):
                    _, G = unicycle_jacobians(np.zeros(3), u, w, scenario.dt)
                    process = G @ scenario.odometry_noise.covariance(u, w) @ G.T * steps
                    overflows = not (np.isfinite(process).all() and math.isfinite(abs(u) * scenario.duration))
            except OverflowError:
                overflows = True
            if overflows:
                raise ValueError(
                    f"{where}: controller.{speed_key}={u!r}, controller.{turn_key}={w!r} overflow over "
                    f"{scenario.duration} s; use physical speeds"
                )
