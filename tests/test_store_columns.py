"""The trial files' column layout, the summaries table that spares reading them, and old directories."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.comparisons.store import directory as store_directory
from filter_zoo.comparisons.store.columns import ROUNDED_BITS, decode, encode
from filter_zoo.comparisons.store.files import LAYOUT_IN_FILE, TRIAL_ARRAYS, dumps
from filter_zoo.comparisons.store.index import INDEX_NAME
from filter_zoo.comparisons.store.tables import drawn_runs
from filter_zoo.comparisons.sweeps.trials import TrialResult

ROWS = 41


def trial(run: int, label: str = "ekf", seed: int = 0) -> TrialResult:
    rng = np.random.default_rng(seed + run)
    truth = np.cumsum(rng.normal(0.0, 0.05, (ROWS, 3)), axis=0)
    means = truth + rng.normal(0.0, 0.02, (ROWS, 3))
    factor = rng.normal(0.0, 0.1, (ROWS, 3, 3))
    covs = factor @ factor.transpose(0, 2, 1) + 1e-4 * np.eye(3)
    costs = [rng.lognormal(-7.0, 0.3, ROWS) for _ in range(4)]
    costs[0][0] = np.nan
    snapshot = rng.normal(0.0, 1.0, (2, 7, 3))
    return TrialResult(
        "tracking", label, run, "ok", "", np.arange(ROWS) * 0.1, truth, means, covs, *costs,
        {"beams_used": np.cumsum(rng.integers(0, 5, ROWS)).astype(float)},
        np.array([0, ROWS - 1]), snapshot, np.full((2, 7), 1 / 7),
    )  # fmt: skip


def test_rounded_columns_keep_the_documented_relative_precision() -> None:
    rng = np.random.default_rng(3)
    values = rng.lognormal(0.0, 5.0, 100_000) * rng.choice([-1.0, 1.0], 100_000)
    data, entry = encode("update_cpu", values)
    back = decode(data, entry)
    relative = np.abs(back - values) / np.abs(values)
    # 11 significant bits, rounded to nearest: at most half a unit in the last place, 2**-11 relative
    # (plus float32's own 2**-24 before rounding).
    assert relative.max() <= 2.0**-ROUNDED_BITS * (1 + 2.0**-12)
    assert relative.max() > 2.0**-ROUNDED_BITS / 2  # ... and not better: the rounding is what is stored
    assert back.dtype == np.float64


def test_infinities_and_nans_survive_and_exact_columns_are_exact() -> None:
    values = np.array([np.inf, -np.inf, np.nan, 0.0, 3e38, 1e-40])
    back = decode(*encode("predict_wall", values))
    np.testing.assert_array_equal(back[:4], values[:4])
    assert np.isfinite(back[4]) and back[5] == pytest.approx(1e-40, rel=1e-3)
    times = np.arange(601) * 0.1 + 1e-13
    np.testing.assert_array_equal(decode(*encode("times", times)), times)


def test_a_trial_round_trips_with_symmetric_covariances_and_exact_truth(tmp_path: Path) -> None:
    original = trial(0)
    store = ResultsStore(tmp_path)
    store.save_trial(original)
    back = store.trial("tracking", "ekf", 0)
    np.testing.assert_array_equal(back.times, original.times)
    np.testing.assert_array_equal(back.true_poses, original.true_poses)
    np.testing.assert_allclose(back.means, original.means, rtol=2.0**-24, atol=0)
    np.testing.assert_array_equal(back.covs, back.covs.transpose(0, 2, 1))
    np.testing.assert_allclose(back.covs, original.covs, rtol=2.0**-ROUNDED_BITS * 1.001, atol=0)
    np.testing.assert_array_equal(back.diagnostics["beams_used"], original.diagnostics["beams_used"])
    assert np.isnan(back.predict_wall[0]) and back.snapshot_steps.tolist() == [0, ROWS - 1]
    # Only the arrays asked for are read.
    assert set(store.per_step("tracking", "ekf", 0, ("times", "means"))) == {"times", "means"}


def test_the_summary_comes_from_the_table_without_opening_unchanged_trial_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = ResultsStore(tmp_path)
    for run in range(3):
        store.save_trial(trial(run))
    with store.lock():
        store.write_summary()
    expected = store.summary()
    assert (tmp_path / INDEX_NAME).exists()

    def refuse(path: Path) -> dict:
        raise AssertionError(f"opened {path}")

    monkeypatch.setattr(store_directory, "read_trial_meta", refuse)
    assert ResultsStore(tmp_path).summary().equals(expected)
    # A trial file rewritten since is read again (its stat no longer matches its row) ...
    store.save_trial(dataclasses.replace(trial(1, seed=50), run=1))
    with pytest.raises(AssertionError, match="run-1.npz"):
        ResultsStore(tmp_path).summary()
    monkeypatch.undo()
    changed = ResultsStore(tmp_path).summary()
    assert changed["position_rmse"].iloc[1] != expected["position_rmse"].iloc[1]
    assert changed["position_rmse"].iloc[[0, 2]].tolist() == expected["position_rmse"].iloc[[0, 2]].tolist()


def test_the_table_keeps_no_layout_and_arrays_read_through_it_are_the_files(tmp_path: Path) -> None:
    store = ResultsStore(tmp_path)
    original = trial(0)
    store.save_trial(original)
    with store.lock():
        store.write_summary()
    with np.load(tmp_path / INDEX_NAME) as table:
        record = json.loads(table["meta"][table["offsets"][0] : table["offsets"][1]].tobytes())
    assert record["layout"] == LAYOUT_IN_FILE and record["metrics"]
    fresh = ResultsStore(tmp_path)
    fresh.summary()  # the metadata now comes from the table's record
    back = fresh.per_step("tracking", "ekf", 0, ("covs", "true_poses"))
    np.testing.assert_array_equal(back["true_poses"], original.true_poses)
    np.testing.assert_allclose(back["covs"], original.covs, rtol=2.0**-ROUNDED_BITS * 1.001, atol=0)


def test_a_damaged_summaries_table_is_rebuilt_from_the_trial_files(tmp_path: Path) -> None:
    store = ResultsStore(tmp_path)
    for run in range(2):
        store.save_trial(trial(run))
    expected = store.summary()
    (tmp_path / INDEX_NAME).write_bytes(b"PK\x03\x04 not a zip")
    assert ResultsStore(tmp_path).summary().equals(expected)
    assert ResultsStore(tmp_path).skipped_files() == []


def test_a_directory_of_plain_float64_files_is_read_and_migrated_with_its_metadata_kept(tmp_path: Path) -> None:
    original = trial(0)
    path = ResultsStore(tmp_path).trial_path("tracking", "ekf", 0)
    path.parent.mkdir(parents=True)
    # An earlier version's file: float64 members, metadata without "layout", metrics as they were computed then.
    meta = {"scenario": "tracking", "label": "ekf", "run": 0, "status": "ok", "error": "", "kidnap_step": -1}
    meta |= {"info": {"estimator": "ekf"}, "metrics": {"position_rmse": 0.125}, "diagnostics": {}}
    arrays = {name: getattr(original, name) for name in TRIAL_ARRAYS}
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays, **{"diagnostics/beams_used": arrays["times"]})
    before = path.stat().st_size
    old = ResultsStore(tmp_path).trial("tracking", "ekf", 0)
    np.testing.assert_array_equal(old.covs, original.covs)
    assert ResultsStore(tmp_path).migrate() == (0, 1)
    migrated = ResultsStore(tmp_path)
    assert migrated.summary()["position_rmse"].tolist() == [0.125]  # kept, not recomputed
    assert "layout" in migrated.trial_meta("tracking", "ekf", 0) and path.stat().st_size < before
    np.testing.assert_array_equal(migrated.trial("tracking", "ekf", 0).true_poses, original.true_poses)
    assert ResultsStore(tmp_path).migrate() == (0, 0)  # nothing left to do
    assert (tmp_path / INDEX_NAME).exists() and (tmp_path / "summary.csv").exists()


def test_figures_draw_at_most_the_stated_number_of_runs_evenly_spaced() -> None:
    assert drawn_runs([3, 5, 9]) == [3, 5, 9]
    runs = list(range(0, 2000, 2))
    drawn = drawn_runs(runs)
    assert len(drawn) == 200 and drawn[0] == 0 and drawn[-1] == 1998
    assert max(np.diff(drawn)) - min(np.diff(drawn)) <= 2  # evenly spaced, to one run either way
    assert drawn_runs(runs) == drawn  # the same for every estimator with these runs


def test_dumps_of_the_layout_is_plain_json() -> None:
    data, entry = encode("covs", np.zeros((2, 3, 3)))
    assert json.loads(dumps(entry)) == entry and data.dtype == np.uint8 and entry["stored_shape"] == [2, 6]
