"""Exercise 3 as the assignment ran it: sweep size, stored trials read without simulating, paired arms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from filter_zoo.comparisons import exercises
from filter_zoo.comparisons.exercises.store import ExerciseStore, MissingExerciseError
from filter_zoo.comparisons.judging.intervals import wilson_interval
from filter_zoo.comparisons.measures.metrics import trial_metrics

SMALL = {"runs": 2, "extra_runs": 1, "duration": 3.0, "counts": (50, 100)}


def test_the_sweep_size_tells_fifty_from_ninety_percent():
    required = exercises.runs_to_separate()
    # Checked by hand: at 20 runs, 10/20 reaches 0.701 and 18/20 starts at 0.699 (overlap); at 21 they part.
    assert required == 21
    assert wilson_interval(10, 20)[2] > wilson_interval(18, 20)[1]
    runs = exercises.exercise_settings()["exercise3"]["runs"]
    assert runs >= required
    assert wilson_interval(round(0.5 * runs), runs)[2] < wilson_interval(round(0.9 * runs), runs)[1]


def test_runs_to_separate_rejects_rates_in_the_wrong_order():
    with pytest.raises(ValueError, match="low"):
        exercises.runs_to_separate(0.9, 0.5)


def test_localised_uses_the_metrics_rule():
    times = np.linspace(0.0, 10.0, 101)
    errors = np.full(101, 0.3)
    errors[95:] = 0.6  # above 0.5 m inside the last 10 %: lost at 0.5 m, and at 0.2 m throughout
    zeros = np.zeros(101)
    for threshold in (0.5, 0.2, 0.7):
        expected = not trial_metrics(
            times,
            np.zeros((101, 3)),
            np.column_stack([errors, zeros, zeros]),
            np.tile(np.eye(3), (101, 1, 1)),
            zeros,
            zeros,
            threshold=threshold,
        ).lost
        assert exercises.localised(times, errors, threshold) == expected
    assert exercises.localised(times, errors, 0.7) and not exercises.localised(times, errors, 0.5)


def test_arms_start_at_the_origin_with_the_assignment_filter_first():
    scenarios = exercises.exercise_three_scenarios(60.0)
    assert scenarios["origin"].start.kind == "fixed" and scenarios["origin"].start.pose == (0.0, 0.0, 0.0)
    assert scenarios["origin"].prior_spec.kind == "uniform"
    assert scenarios["origin-kidnapped"].kidnap_time == pytest.approx(30.0)
    arms = exercises.exercise_three_arms(30, 10)
    assert arms[0].label == "pf-seed"  # the defaults: 50 particles, true heading
    assert [arm.params["particle_count"] for arm in arms[:5]] == list(exercises.PARTICLE_COUNTS)
    extras = [arm for arm in arms if "heading_source" in arm.params]
    assert {arm.params["heading_source"] for arm in extras} == {"odometry", "particle"}
    assert all(arm.runs == 10 for arm in extras)


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    path = tmp_path_factory.mktemp("exercise3")
    result = exercises.exercise_three(**SMALL, store=ExerciseStore(path))
    return path, result


def test_stored_trials_read_back_without_simulating(stored, monkeypatch):
    path, result = stored
    files = {file: file.stat().st_mtime_ns for file in (path / "exercises").rglob("*.npz")}
    assert len(files) == len(result.trials)

    def refuse(*args, **kwargs):
        raise AssertionError("stored Exercise 3 trials must not be simulated or run again")

    monkeypatch.setattr("filter_zoo.comparisons.scenarios.model.Scenario.simulate", refuse)
    monkeypatch.setattr("filter_zoo.comparisons.sweeps.trials.run_trial", refuse)
    for compute in (False, True):
        again = exercises.exercise_three(**SMALL, store=ExerciseStore(path), compute=compute)
        assert again.table().equals(result.table())
    assert {file: file.stat().st_mtime_ns for file in files} == files


def test_missing_trials_are_not_computed_when_reading(tmp_path):
    with pytest.raises(MissingExerciseError, match="is not stored"):
        exercises.exercise_three(**SMALL, store=ExerciseStore(tmp_path), compute=False)
    assert not any((tmp_path / "exercises").rglob("*.npz")) if (tmp_path / "exercises").exists() else True


def test_arms_of_a_scenario_share_their_recordings(stored):
    _, result = stored
    for run in range(SMALL["runs"]):
        origin = [result.trials[arm.name, run] for arm in result.arms if arm.scenario == "origin" and run < arm.runs]
        for trial in origin[1:]:
            assert np.array_equal(trial.true_poses, origin[0].true_poses)
        kidnapped = [result.trials[arm.name, run] for arm in result.arms if arm.scenario == "origin-kidnapped"]
        assert np.array_equal(kidnapped[0].true_poses, kidnapped[1].true_poses)
        # Half way through 30 steps (the recording's step index of the teleport).
        assert kidnapped[0].kidnap_step in (14, 15)
        assert origin[0].true_poses[0].tolist() == [0.0, 0.0, 0.0]


def test_table_and_rates_are_consistent(stored):
    _, result = stored
    table = result.table()
    rates = result.rates()
    assert list(rates["arm"]) == [arm.name for arm in result.arms]
    for _, row in rates.iterrows():
        group = table[table["arm"] == row["arm"]]
        assert row["runs"] == len(group)
        for threshold in exercises.THRESHOLDS:
            successes = int(group[f"localised {threshold:g} m"].sum())
            assert row[f"localised {threshold:g} m"] == successes
            rate, low, high = wilson_interval(successes, len(group))
            assert row[f"Wilson low {threshold:g} m"] == pytest.approx(low)
            assert row[f"Wilson high {threshold:g} m"] == pytest.approx(high)
    kidnapped = table[table["arm"] == "kidnapped"]
    assert kidnapped["localised 0.5 m before kidnap"].notna().all()
    assert table.loc[table["arm"] == "N = 50", "localised 0.5 m before kidnap"].isna().all()
    # A trial localised at 0.2 m is localised at 0.5 m (the stricter threshold implies the looser).
    assert (~table["localised 0.2 m"] | table["localised 0.5 m"]).all()
    assert math.isfinite(result.cpu_seconds) and result.cpu_seconds > 0


def test_paired_flags_pair_by_run(stored):
    _, result = stored
    paired = result.paired_flags("N = 50", "N = 100", "localised 0.5 m")
    assert paired.n == SMALL["runs"] and paired.test == "exact-unconditional"
    a = result.column("N = 50", "localised 0.5 m").astype(float)
    b = result.column("N = 100", "localised 0.5 m").astype(float)
    assert paired.effect == pytest.approx(float((b - a).mean()))
    before = result.paired_flags("kidnapped:localised 0.5 m before kidnap", "kidnapped", "localised 0.5 m")
    assert before.n == SMALL["runs"]
