"""The assignment's experiments: Exercise 1 integration, Exercise 2 robustness metrics, and their stored runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from filter_zoo.comparisons import exercises as experiments
from filter_zoo.comparisons.exercises.store import ExerciseStore, MissingExerciseError
from filter_zoo.reports.exercise_figures import exercise_one_figures
from filter_zoo.world.kinematics import exercise_one_exact


@pytest.fixture(scope="module")
def exercise_one() -> experiments.ExerciseOne:
    return experiments.exercise_one()


def test_reference_matches_the_closed_form_heading():
    # theta(t) = sin(t) exactly for w = cos(t); the reference must reproduce it to its tolerance.
    solution = experiments.reference_solution("continuous", 10.0)
    times = np.linspace(0.0, 10.0, 57)
    assert np.max(np.abs(solution(times)[:, 2] - exercise_one_exact(times))) < 1e-9


def test_loop_reference_holds_the_command_for_each_second():
    # With w = cos(floor t) the heading is piecewise linear: theta(n + s) = sum_{j<n} cos(j) + s cos(n).
    solution = experiments.reference_solution("1 Hz loop", 10.0)
    times = np.array([0.5, 1.0, 2.25, 7.75, 10.0])
    expected = [sum(math.cos(j) for j in range(int(t))) + (t - int(t)) * math.cos(int(t)) for t in times]
    assert np.allclose(solution(times)[:, 2], expected, atol=1e-9)


def test_euler_converges_with_order_one(exercise_one):
    runs = exercise_one.select("continuous", "Euler")
    assert [run.dt for run in runs] == list(experiments.CONTINUOUS_STEPS)
    # Asymptotic regime: dt = 0.1 and 0.01 (dt = 1 is far outside it).
    assert experiments.observed_order(runs[-2:]) == pytest.approx(1.0, abs=0.1)
    errors = [run.final_error for run in runs]
    assert errors == sorted(errors, reverse=True)


def test_rk4_converges_with_order_four(exercise_one):
    runs = exercise_one.select("continuous", "RK4")
    assert experiments.observed_order(runs[1:3]) == pytest.approx(4.0, abs=0.15)
    assert experiments.observed_order(runs[2:4]) == pytest.approx(4.0, abs=0.15)
    # RK4 beats Euler at every step size.
    euler = exercise_one.select("continuous", "Euler")
    assert all(r.final_error < e.final_error for r, e in zip(runs, euler))


def test_evaluation_counts_are_exact(exercise_one):
    table = exercise_one.table()
    for _, row in table[table["method"].isin(["Euler", "RK4"])].iterrows():
        steps = math.ceil(exercise_one.duration / row["dt (s)"] - 1e-9)
        per_step = 1 if row["method"] == "Euler" else 4
        assert row["derivative evaluations"] == steps * per_step


def test_adaptive_fixes_the_under_sampled_loop(exercise_one):
    for base in ("Euler", "RK4"):
        fixed = {run.dt: run for run in exercise_one.select("1 Hz loop", base)}
        for run in exercise_one.select("1 Hz loop", f"adaptive {base}"):
            assert run.final_error < fixed[run.dt].final_error / 100
            # Tolerance is per unit time, so the accumulated error stays near tolerance * duration.
            assert run.final_error < experiments.ADAPTIVE_TOLERANCE * exercise_one.duration
            assert run.evaluations > fixed[run.dt].evaluations


def test_figures_are_written(exercise_one, tmp_path):
    from filter_zoo.reports.figures import FigureWriter

    saved = exercise_one_figures(exercise_one, FigureWriter(tmp_path))
    assert len(saved) == 7
    for figure in saved:
        assert figure.path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _straight(steps: int = 100, dt: float = 0.1, speed: float = 0.1):
    times = np.arange(steps + 1) * dt
    poses = np.stack([speed * times, np.zeros_like(times), np.zeros_like(times)], axis=1)
    executed = np.tile([speed, 0.0], (steps, 1))
    return times, poses, executed, np.zeros(steps, dtype=bool)


def test_straight_run_has_no_stuck_time_and_no_turning():
    times, poses, executed, collisions = _straight()
    metrics = experiments.robustness_metrics(times, poses, executed, collisions)
    assert metrics["distance (m)"] == pytest.approx(1.0)
    assert metrics["time stuck (s)"] == 0.0
    assert metrics["collisions"] == 0.0
    assert metrics["mean |dw/dt| (rad/s^2)"] == 0.0
    assert metrics["mean |dtheta/dt| (rad/s)"] == 0.0


def test_standing_still_counts_every_window_as_stuck():
    times, poses, executed, collisions = _straight(speed=0.0)
    metrics = experiments.robustness_metrics(times, poses, executed, collisions)
    # 101 poses, 2 s window = 20 steps: windows start at t_0 .. t_80, 81 of them, 0.1 s each.
    assert metrics["time stuck (s)"] == pytest.approx(8.1)
    assert metrics["distance (m)"] == 0.0


def test_slow_but_moving_robot_is_not_stuck():
    # 0.03 m/s covers 0.06 m in 2 s, above the 0.05 m stuck distance.
    times, poses, executed, collisions = _straight(speed=0.03)
    assert experiments.robustness_metrics(times, poses, executed, collisions)["time stuck (s)"] == 0.0


def test_turning_rates_on_known_commands():
    steps, dt = 50, 0.1
    times = np.arange(steps + 1) * dt
    turn = 0.5
    poses = np.stack([np.zeros_like(times), np.zeros_like(times), turn * times], axis=1)
    executed = np.tile([0.0, turn], (steps, 1))
    metrics = experiments.robustness_metrics(times, poses, executed, np.zeros(steps, dtype=bool))
    assert metrics["mean |dtheta/dt| (rad/s)"] == pytest.approx(turn)
    assert metrics["mean |dw/dt| (rad/s^2)"] == 0.0
    # Bang-bang steering: w flips between +1 and -1 every step, |dw/dt| = 2 / dt.
    executed[:, 1] = np.where(np.arange(steps) % 2 == 0, 1.0, -1.0)
    metrics = experiments.robustness_metrics(times, poses, executed, np.zeros(steps, dtype=bool))
    assert metrics["mean |dw/dt| (rad/s^2)"] == pytest.approx(2.0 / dt)


def test_steering_jumps_count_only_abrupt_changes():
    steps, dt = 60, 0.1
    times = np.arange(steps + 1) * dt
    poses = np.zeros((steps + 1, 3))
    executed = np.zeros((steps, 2))
    # Three switches of 0.785 rad/s (above the 0.4 threshold) and a slow ramp of 0.01 rad/s per step (below).
    executed[10:20, 1] = np.pi / 4
    executed[30:40, 1] = -np.pi / 4
    executed[40:, 1] = -np.pi / 4 + 0.01 * np.arange(steps - 40)
    metrics = experiments.robustness_metrics(times, poses, executed, np.zeros(steps, dtype=bool))
    # Jumps at steps 10, 20 and 30 over a 6 s run: 30 per minute.
    assert metrics["steering jumps (1/min)"] == pytest.approx(3 * 60 / 6.0)


def test_collision_episodes_and_time():
    times, poses, executed, _ = _straight(steps=6)
    collisions = np.array([True, True, False, False, True, False])
    metrics = experiments.robustness_metrics(times, poses, executed, collisions)
    assert metrics["collisions"] == 2.0
    assert metrics["collision time (s)"] == pytest.approx(0.3)


def test_bad_shapes_are_rejected():
    times, poses, executed, collisions = _straight()
    with pytest.raises(ValueError, match="collisions"):
        experiments.robustness_metrics(times, poses, executed, collisions[:-1])


def test_exercise_two_compares_both_controllers_on_the_same_starts():
    result = experiments.exercise_two(seeds=2, duration=5.0, noise_levels=(0.05,))
    runs = result.runs
    assert sorted(runs["controller"].unique()) == ["Braitenberg", "rule-based"]
    assert len(runs) == 4
    starts = runs.groupby("seed")["start"].nunique()
    assert (starts == 1).all()
    table = result.table()
    assert list(table["seeds"]) == [2, 2]
    for _, row in table.iterrows():
        subset = runs[runs["controller"] == row["controller"]]
        assert row["distance (m)"] == pytest.approx(subset["distance (m)"].mean())
    for recording in result.paths.values():
        assert recording.arena.is_valid(recording.poses).all()
    again = experiments.exercise_two(seeds=2, duration=5.0, noise_levels=(0.05,))
    assert again.runs.drop(columns="start").equals(runs.drop(columns="start"))


def test_exercise_two_rejects_bad_seed_count():
    with pytest.raises(ValueError, match="seeds"):
        experiments.exercise_two(seeds=0)


def test_stored_exercises_read_back_equal_and_are_not_recomputed(tmp_path, monkeypatch):
    settings = {
        "exercise1": {"duration": 4.0, "continuous_steps": (0.5, 0.1), "loop_steps": (1.5,)},
        "exercise2": {"seeds": 2, "duration": 4.0, "noise_levels": (0.05,)},
    }
    store = experiments.run_exercises(tmp_path, settings)
    files = {path: path.stat().st_mtime_ns for path in store.path.rglob("*") if path.is_file()}
    one, two, three = experiments.load_exercises(tmp_path)
    assert three is None  # these settings have no Exercise 3
    fresh_one = experiments.exercise_one(**settings["exercise1"])
    fresh_two = experiments.exercise_two(**settings["exercise2"])
    assert one.table().equals(fresh_one.table())
    for stored, fresh in zip(one.runs, fresh_one.runs):
        assert np.array_equal(stored.states, fresh.states) and np.array_equal(stored.times, fresh.times)
    assert two.runs.equals(fresh_two.runs)
    for name, recording in two.paths.items():
        assert recording.equals(fresh_two.paths[name])
    # Re-running computes nothing: every file is left as it was.
    monkeypatch.setattr("filter_zoo.world.simulation.simulate", _no_simulation)
    experiments.run_exercises(tmp_path, settings)
    assert {path: path.stat().st_mtime_ns for path in files} == files
    # A new setting adds runs beside the old ones; the seeds of the old runs are unchanged.
    monkeypatch.undo()
    more = {**settings, "exercise2": {**settings["exercise2"], "seeds": 3}}
    experiments.run_exercises(tmp_path, more)
    grown = experiments.load_exercises(tmp_path).two.runs
    assert len(grown) == 6 and grown[grown["seed"] < 2].reset_index(drop=True).equals(two.runs)
    record = ExerciseStore(tmp_path).read_json("control/runs/rule-based_sigma=0.05_T=4_analytic_seed=2_metrics=2-2")
    assert record["spawn_keys"] == {"root_seed": 2, "start": [2, 2, 0], "noise": list(record["spawn_keys"]["noise"])}
    assert record["spawn_keys"]["noise"][:3] == [2, 2, 1]


def _no_simulation(*args, **kwargs):
    raise AssertionError("stored runs must not be simulated again")


def test_reading_missing_exercises_computes_nothing(tmp_path):
    assert experiments.load_exercises(tmp_path) is None
    with pytest.raises(MissingExerciseError, match="is not stored"):
        experiments.exercise_two(seeds=1, duration=2.0, store=ExerciseStore(tmp_path), compute=False)
    assert not (tmp_path / "exercises").exists()
