"""The user guide's recipe "Add a scenario", followed from outside the package.

Two routes: a scenario registered from Python, which ``filter-zoo list`` shows
and every command takes by name like a built-in; and a scenario file (one
TOML file), which every command takes by its path.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import numpy as np
import pytest

from filter_zoo.comparisons.scenarios import (
    SCENARIOS,
    PriorSpec,
    Scenario,
    StartDistribution,
    get_scenario,
    load_scenario,
    register_scenario,
)
from filter_zoo.reports.cli import main
from filter_zoo.world.maps.arena import Arena, Cylinder
from filter_zoo.world.recording import Recording

NAME = "test-two-pillars"
DESCRIPTION = "Two pillars, tracking from a known start (registered by a test)"


def two_pillars(name: str) -> Scenario:
    """The scenario both routes describe, in Python."""
    return Scenario(
        name,
        description=DESCRIPTION,
        arena=Arena(cylinders=(Cylinder(0.8, 0.8, 0.25), Cylinder(-0.8, 0.8, 0.25))),
        duration=3.0,
        ray_caster="analytic",
        start=StartDistribution("fixed", pose=(-1.0, -1.0, 0.5)),
        prior_spec=PriorSpec("gaussian", std=(0.05, 0.05, 0.05)),
    )


@pytest.fixture
def registered() -> Iterator[Scenario]:
    scenario = register_scenario(two_pillars(NAME))
    yield scenario
    SCENARIOS.pop(NAME)


def test_a_registered_scenario_is_listed_and_found_by_name(registered: Scenario, capsys) -> None:
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(line.split()[:1] == [NAME] and line.endswith(DESCRIPTION) for line in lines)
    assert get_scenario(NAME) is registered
    with pytest.raises(ValueError, match="already registered"):
        register_scenario(dataclasses.replace(registered, description="another"))
    with pytest.raises(ValueError, match="must be a Scenario"):
        register_scenario("tracking")  # type: ignore[arg-type]
    assert get_scenario(NAME) is registered


def test_the_command_line_runs_it_by_name(registered: Scenario, tmp_path, capsys) -> None:
    out = tmp_path / "run.npz"
    assert main(["simulate", NAME, "--seed", "4", "--out", str(out)]) == 0
    recording = Recording.load(out)
    assert recording.steps == 30 and recording.arena == registered.arena
    np.testing.assert_array_equal(recording.ranges, registered.simulate(4).ranges)
    results = tmp_path / "results"
    assert main(["run", NAME, "--estimators", "ekf", "--runs", "1", "--workers", "1", "--out", str(results)]) == 0
    assert "ekf" in capsys.readouterr().out


def test_a_scenario_file_may_start_from_it(registered: Scenario, tmp_path) -> None:
    path = tmp_path / "longer.toml"
    path.write_text(f'name = "two-pillars-longer"\nbase = "{NAME}"\nduration = 6.0\n', encoding="utf-8")
    scenario = load_scenario(path)
    assert scenario.duration == 6.0 and scenario.arena == registered.arena and scenario.name == "two-pillars-longer"


def test_the_file_route_is_one_toml_file(tmp_path) -> None:
    path = tmp_path / "two-pillars.toml"
    path.write_text(
        f"""\
name = "two-pillars-file"
description = "{DESCRIPTION}"
duration = 3.0
ray_caster = "analytic"

[arena]
cylinders = [{{ x = 0.8, y = 0.8, radius = 0.25 }}, {{ x = -0.8, y = 0.8, radius = 0.25 }}]

[start]
kind = "fixed"
pose = [-1.0, -1.0, 0.5]

[prior]
kind = "gaussian"
std = [0.05, 0.05, 0.05]
""",
        encoding="utf-8",
    )
    scenario = get_scenario(str(path))
    twin = two_pillars("two-pillars-file")
    assert scenario == twin
    np.testing.assert_array_equal(scenario.simulate(1).ranges, twin.simulate(1).ranges)
