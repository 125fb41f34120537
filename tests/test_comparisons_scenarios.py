"""Scenarios: every built-in with every registered estimator, scenario files, errors that name the key."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from filter_zoo import estimators
from filter_zoo.comparisons.scenarios import (
    MAX_DURATION,
    MAX_FILE_BYTES,
    SCENARIOS,
    PriorSpec,
    Scenario,
    StartDistribution,
    get_scenario,
    list_scenarios,
    load_scenario,
    scenario_from_dict,
)
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, run_trial
from filter_zoo.estimators.priors import GaussianPrior, UniformPrior
from filter_zoo.reports import cli
from filter_zoo.world.controllers import RuleBased
from filter_zoo.world.maps.arena import Arena, Cylinder
from filter_zoo.world.sensors.noise import GaussianRangeNoise, OdometryNoise, StudentTRangeNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder

EXAMPLE = Path(__file__).resolve().parent.parent / "comparisons" / "scenarios" / "examples" / "tracking-rule-based.toml"


#: Built-ins on their own maps (grids and scene worlds compare by identity).
_OWN_WORLDS = {"office", "samurai"}


@pytest.mark.parametrize("name", sorted(SCENARIOS.simulated()))  # the replayed log: tests/test_real_logs.py
def test_every_builtin_runs_for_every_registered_estimator(name: str) -> None:
    # Short but on the scenario's own sensor (PyBullet for the built-ins).
    scenario = SCENARIOS[name].with_duration(2.0)
    recording = scenario.simulate(seed=3)
    assert recording.steps == 20 and recording.extra["scenario"] == name
    for index, estimator in enumerate(sorted(estimators.available())):
        result = run_trial(scenario, EstimatorConfig(estimator), recording, seed=index)
        assert result.ok, estimator
        assert np.isfinite(result.means).all() and np.isfinite(result.covs).all(), estimator
        assert result.means.shape == (21, 3) and np.isnan(result.predict_wall[0]) and (result.update_wall > 0).all()
        metrics = result.metrics()
        assert math.isfinite(metrics.position_rmse) and metrics.step_cost_mean > 0, estimator


def test_builtins_are_what_their_descriptions_say() -> None:
    assert set(list_scenarios()) == {
        "tracking",
        "global",
        "kidnapped",
        "heavy-tailed",
        "gaussian-twin",
        "near-cylinder",
        "offset-arena",
        "wide-belief",
        "office",
        "samurai",
        "aces",
    }
    assert all(list_scenarios().values())
    assert SCENARIOS["global"].prior_spec.kind == "uniform"
    kidnapped = SCENARIOS["kidnapped"].simulate(seed=1)
    assert kidnapped.kidnap_step == 299  # t = 30 s of 60 s at 10 Hz lands in poses[300]
    assert isinstance(SCENARIOS["heavy-tailed"].rangefinder.noise, StudentTRangeNoise)
    assert SCENARIOS["heavy-tailed"].model().rangefinder == SCENARIOS["heavy-tailed"].rangefinder  # told the truth
    # gaussian-twin: the heavy-tailed runs, readings redrawn with a Gaussian of the t's variance (and told so).
    twin, heavy = SCENARIOS["gaussian-twin"], SCENARIOS["heavy-tailed"]
    assert twin.recordings_key == "heavy-tailed" and twin.model().rangefinder.noise.variance == pytest.approx(
        heavy.rangefinder.noise.variance
    )
    from filter_zoo.comparisons.sweeps.workers import world_seed

    short = [dataclasses.replace(s, duration=3.0, ray_caster="analytic") for s in (heavy, twin)]
    runs = [s.simulate(world_seed(0, s.recordings_key, 1)) for s in short]
    assert np.array_equal(runs[0].poses, runs[1].poses) and np.array_equal(runs[0].odometry, runs[1].odometry)
    both = np.isfinite(runs[0].ranges) & np.isfinite(runs[1].ranges)
    assert not np.array_equal(runs[0].ranges[both], runs[1].ranges[both])
    offset = SCENARIOS["offset-arena"]
    assert offset.arena.centre == (1.0, 1.0) and offset.arena.cylinders == (Cylinder(1.5, 1.6, 0.3),)
    # near-cylinder: the robot's centre stays within 0.2 m of the cylinder's surface and never touches it.
    orbit = SCENARIOS["near-cylinder"].simulate(seed=2)
    cylinder = orbit.arena.cylinders[0]
    gap = np.hypot(orbit.poses[:, 0] - cylinder.x, orbit.poses[:, 1] - cylinder.y) - cylinder.radius
    assert gap.max() < 0.2 and gap.min() > orbit.arena.robot_radius and not orbit.collisions.any()


def test_wide_belief_laps_close_to_two_walls_and_the_cylinder_with_a_wide_belief() -> None:
    scenario = SCENARIOS["wide-belief"]
    assert scenario.prior_spec.std == (0.3, 0.3, 0.3) and scenario.rangefinder.noise.variance == pytest.approx(0.09)
    lap = scenario.simulate(seed=3)
    cylinder = lap.arena.cylinders[0]
    to_cylinder = np.hypot(lap.poses[:, 0] - cylinder.x, lap.poses[:, 1] - cylinder.y) - cylinder.radius
    to_top, to_right = 2.0 - lap.poses[:, 1], 2.0 - lap.poses[:, 0]
    # Each clearance drops below the prior's 0.3 m standard deviation on the lap, without a collision.
    assert max(to_cylinder.min(), to_top.min(), to_right.min()) < 0.3 and not lap.collisions.any()
    assert to_cylinder.min() > lap.arena.robot_radius


def test_simulate_is_seeded_and_the_prior_is_shared() -> None:
    scenario = dataclasses.replace(SCENARIOS["tracking"].with_duration(3.0), ray_caster="analytic")
    first, again, other = scenario.simulate(seed=8), scenario.simulate(seed=8), scenario.simulate(seed=9)
    assert first.equals(again) and not np.array_equal(first.poses, other.poses)
    prior = scenario.prior(first)
    assert isinstance(prior, GaussianPrior)
    np.testing.assert_array_equal(prior.mean, first.extra["prior_mean"])
    np.testing.assert_allclose(prior.cov, np.diag([0.01, 0.01, 0.01]))
    assert isinstance(SCENARIOS["global"].prior(first), UniformPrior)
    generator = np.random.default_rng(4)
    assert scenario.simulate(rng=generator).steps == 30
    with pytest.raises(ValueError, match="seed or rng"):
        scenario.simulate(seed=1, rng=generator)


def test_start_distributions_draw_valid_poses() -> None:
    arena = Arena()
    rng = np.random.default_rng(0)
    near_wall = StartDistribution("gaussian", (1.9, 0.0, 0.0), (0.2, 0.2, 0.1))
    draws = np.array([near_wall.draw(arena, rng) for _ in range(50)])
    assert arena.is_valid(draws).all() and draws[:, 0].std() > 0.02
    with pytest.raises(ValueError, match="start.pose"):
        StartDistribution("fixed", (0.5, 0.6, 0.0)).draw(arena, rng)  # inside the cylinder


PYTHON_TWIN = Scenario(
    name="my-scenario",
    description="written twice",
    arena=Arena(half_size=1.5, cylinders=(Cylinder(0.2, -0.3, 0.25),)),
    rangefinder=Rangefinder(max_range=2.5, noise=GaussianRangeNoise(0.08)),
    odometry_noise=OdometryNoise(speed_fraction=0.15),
    controller=RuleBased(u_max=0.15),
    duration=4.0,
    dt=0.2,
    start=StartDistribution("gaussian", (-0.8, -0.8, 0.5), (0.1, 0.1, 0.2)),
    prior_spec=PriorSpec("gaussian", (0.2, 0.2, 0.1)),
    assumed_rangefinder=Rangefinder(max_range=2.5, noise=StudentTRangeNoise(0.08, 4.0)),
    assumed_odometry=OdometryNoise(speed_fraction=0.3, turn_fraction=0.3),
    kidnap_time=2.0,
    kidnap_pose=(0.8, 0.8, -1.0),
    ray_caster="analytic",
    integrator="euler",
)
TOML_TWIN = """
[scenario]
name = "my-scenario"
description = "written twice"
duration = 4
dt = 0.2
ray_caster = "analytic"
integrator = "euler"
arena = { half_size = 1.5, cylinders = [{ x = 0.2, y = -0.3, radius = 0.25 }] }
rangefinder = { max_range = 2.5, noise = { type = "gaussian", sigma = 0.08 } }
odometry = { speed_fraction = 0.15 }
controller = { type = "rule-based", u_max = 0.15 }
start = { kind = "gaussian", pose = [-0.8, -0.8, 0.5], std = [0.1, 0.1, 0.2] }
prior = { kind = "gaussian", std = [0.2, 0.2, 0.1] }
# Model tables override the truth's fields: max_range 2.5 is inherited.
model = { odometry = { speed_fraction = 0.3, turn_fraction = 0.3 }, rangefinder = { noise = { type = "student-t", sigma = 0.08, dof = 4 } } }
kidnap = { time = 2.0, pose = [0.8, 0.8, -1.0] }
"""


def test_a_toml_scenario_and_the_same_scenario_in_python_give_identical_trials(tmp_path: Path) -> None:
    path = tmp_path / "twin.toml"
    path.write_text(TOML_TWIN)
    loaded = load_scenario(path)
    assert loaded == PYTHON_TWIN
    assert get_scenario(str(path)) == PYTHON_TWIN
    from_file, from_python = loaded.simulate(seed=12), PYTHON_TWIN.simulate(seed=12)
    assert from_file.equals(from_python) and from_file.kidnap_step == 9
    for name in ("pf", "ekf"):
        a = run_trial(loaded, EstimatorConfig(name), from_file, seed=5)
        b = run_trial(PYTHON_TWIN, EstimatorConfig(name), from_python, seed=5)
        assert a.same_estimates(b)


@pytest.mark.parametrize("name", sorted(SCENARIOS.simulated()))  # a log scenario's tables are a [log] file's
def test_every_builtin_round_trips_through_its_tables(name: str) -> None:
    back = scenario_from_dict(SCENARIOS[name].to_dict())
    assert back.to_dict() == SCENARIOS[name].to_dict()
    if name not in _OWN_WORLDS:  # grids and scene worlds compare by identity; their tables are compared above
        assert back == SCENARIOS[name]


def test_the_shipped_example_loads() -> None:
    example = load_scenario(EXAMPLE)
    assert example.name == "tracking-rule-based" and isinstance(example.controller, RuleBased)
    assert example.model().odometry == OdometryNoise(speed_fraction=0.2, turn_fraction=0.2)
    assert example.odometry_noise == OdometryNoise()
    untold = load_scenario(EXAMPLE.parent / "heavy-tailed-gaussian-model.toml")
    truth = SCENARIOS["heavy-tailed"].rangefinder
    assert (
        untold.recordings_key == "heavy-tailed"
        and untold.rangefinder == truth
        and untold.model().rangefinder.noise == GaussianRangeNoise(0.05 * math.sqrt(3))
    )
    assert untold.model().rangefinder.noise.variance == pytest.approx(truth.noise.variance)
    based = scenario_from_dict({"name": "mine", "base": "kidnapped", "ray_caster": "analytic"})
    assert based == dataclasses.replace(SCENARIOS["kidnapped"], name="mine", ray_caster="analytic")
    # The keys of 0.2 (stored sweeps, old scenario files) read under their new names.
    legacy = scenario_from_dict({"name": "mine", "base": "kidnapped", "sensor": "analytic", "world": "kidnapped"})
    assert legacy == dataclasses.replace(based, recordings_from="kidnapped")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('name = "x"\ndurration = 3', ["scenario.durration", "allowed keys", "duration"]),
        ('name = "x"\n[start]\nkind = "circle"', ["scenario.start.kind", "'circle'", "'fixed', 'uniform', 'gaussian'"]),
        ('name = "x"\n[start]\nwhere = 1', ["scenario.start.where", "'kind', 'pose', 'std'"]),
        ('name = "x"\n[prior]\nkind = "flat"', ["scenario.prior.kind", "'gaussian', 'uniform'"]),
        ('name = "x"\n[controller]\ntype = "pid"', ["scenario.controller.type", "'braitenberg'", "'rule-based'"]),
        ('name = "x"\n[controller]\ntype = "constant"\nspeed = 1', ["scenario.controller.speed", "'u', 'w'"]),
        ('name = "x"\n[arena]\nsize = 3', ["scenario.arena.size", "half_size"]),
        (
            'name = "x"\n[rangefinder.noise]\ntype = "cauchy"',
            ["scenario.rangefinder.noise.type", "'cauchy'", "student-t"],
        ),
        ('name = "x"\nsensor = "lidar"', ["scenario.ray_caster", "'pybullet', 'analytic'"]),
        ('name = "x"\nintegrator = "midpoint"', ["scenario.integrator", "rk4"]),
        ('name = "x"\nbase = "nowhere"', ["scenario.base", "tracking"]),
        ('name = "x"\nduration = "long"', ["scenario.duration", "a finite number in (0, 3600]", "'long'"]),
        ('name = "x"\n[odometry]\nspeed_fraction = -1', ["odometry.speed_fraction", ">= 0"]),
        ('name = "x"\n[kidnap]\npose = [0, 0, 0]', ["scenario.kidnap.time"]),
        ('description = "no name"', ["scenario.name"]),
        ('name = "x"\n[start\n', ["not valid TOML"]),
    ],
)
def test_bad_scenario_files_name_the_key_and_the_allowed_values(tmp_path: Path, text: str, expected: list[str]) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as error:
        load_scenario(path)
    message = str(error.value)
    assert str(path) in message
    for part in expected:
        assert part in message, (part, message)


def test_unknown_scenario_lists_the_builtins(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown scenario 'nope'.*tracking, global, kidnapped"):
        get_scenario("nope")
    with pytest.raises(ValueError, match="does not exist"):
        get_scenario(str(tmp_path / "missing.toml"))


def test_scenario_fields_are_validated() -> None:
    with pytest.raises(ValueError, match="scenario.duration"):
        Scenario(name="x", duration=-1.0)
    with pytest.raises(ValueError, match="scenario.kidnap_time"):
        Scenario(name="x", duration=5.0, kidnap_time=6.0)
    with pytest.raises(ValueError, match="scenario.name"):
        Scenario(name="a/b")
    with pytest.raises(ValueError, match="scenario.controller"):
        Scenario(name="x", controller=lambda ranges: (0.0, 0.0))
    short = SCENARIOS["kidnapped"].with_duration(4.0)
    assert short.duration == 4.0 and short.kidnap_time == pytest.approx(2.0)


# ----------------------------------------------------------------------- late or unclear errors, refused up front
DEEP = "[" * 3000 + "]" * 3000
LATE_OR_UNCLEAR = [
    (b'name = "x"\n[arena]\ncylinders = 5\n', "scenario.arena.cylinders must be a list of tables, got 5"),
    (b'name = "x"\n[arena]\ncentre = 1\n', "scenario.arena.centre must be 2 values, each a finite number, got 1"),
    (
        b'name = "x"\n[rangefinder]\nbeam_angles = 7\n',
        "scenario.rangefinder.beam_angles must be a list of values, each a finite number, got 7",
    ),
    (b'name = "x"\nbase = [1]\n', "scenario.base must be one of ['tracking', 'global', "),
    (
        b'name = "x"\n[arena]\ncylinders = [{ x = 0.5, y = "up" }]\n',
        "scenario.arena.cylinders[0].y must be a finite number, got 'up'",
    ),
    (b'name = "caf\xe9"\n', "is not UTF-8 text: byte 0xe9 at position 11 cannot be decoded"),
    (f'name = "x"\nwhere = {DEEP}\n'.encode(), "nests arrays or tables too deeply to be a scenario"),
    (
        b'name = "."\n',
        "scenario.name must be a name of letters, digits, '.', '_' or '-' starting with a letter or digit",
    ),
    (b'name = ".."\n', "got '..'"),
    (b'name = "../escape"\n', "got '../escape'"),
    (b'name = "a\\\\b"\n', "got 'a\\\\b'"),
    (b'name = "x"\nworld = "/tmp"\n', "scenario.recordings_from must be a name of letters"),
    (
        b'name = "x"\n[start]\nkind = "fixed"\npose = [0.5, 0.6, 0.0]\n',
        "scenario.start.pose [0.5, 0.6, 0.0] is outside the walls or inside an obstacle of the arena",
    ),
    (
        b'name = "x"\n[kidnap]\ntime = 5.0\npose = [9.0, 0.0, 0.0]\n',
        "scenario.kidnap_pose [9.0, 0.0, 0.0] is outside the walls or inside an obstacle of the arena",
    ),
    (b'name = "x"\nduration = 1e12\n', "scenario.duration must be a finite number in (0, 3600], got 1000000000000.0"),
    (b'name = "x"\nduration = 3600\ndt = 0.001\n', "scenario.duration / dt must be at most 100000 steps"),
]


@pytest.mark.parametrize(("content", "message"), LATE_OR_UNCLEAR, ids=[m[:40] for _, m in LATE_OR_UNCLEAR])
def test_bad_files_are_refused_before_any_work_with_one_line_naming_file_key_and_value(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, message: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    with pytest.raises(ValueError) as error:
        load_scenario(path)
    assert message in str(error.value)
    assert str(path) in str(error.value)
    out = tmp_path / "results"
    status = cli.main(["run", str(path), "--estimators", "pf", "--runs", "1", "--out", str(out)])
    stderr = capsys.readouterr().err
    assert status == cli.USAGE_ERROR
    assert stderr.count("\n") == 1 and stderr.startswith("filter-zoo: error: ")
    assert " ".join(message.split()) in stderr
    assert not out.exists()  # nothing written


def test_the_same_limits_hold_for_scenarios_built_in_python() -> None:
    for name in (".", "..", "a/b", "", "x" * 101):
        with pytest.raises(ValueError, match="scenario.name must be a name of letters"):
            Scenario(name)
    with pytest.raises(
        ValueError, match=r"scenario.duration must be a finite number in \(0, 3600\], got 1000000000000\.0"
    ):
        Scenario("long", duration=1e12)
    assert Scenario("x" * 100, duration=MAX_DURATION).duration == MAX_DURATION


def test_a_huge_file_is_refused_without_parsing(tmp_path: Path) -> None:
    path = tmp_path / "huge.toml"
    path.write_bytes(b'name = "x"\n' + b"#" * MAX_FILE_BYTES)
    with pytest.raises(ValueError, match=f"more than the {MAX_FILE_BYTES} a scenario file may have"):
        load_scenario(path)
