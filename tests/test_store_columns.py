"""The trial files' column layout, the summaries table that spares reading them, and old directories."""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.comparisons.store import directory as store_directory
from filter_zoo.comparisons.store.columns import (
    COV_QUANTUM,
    QUANTUM,
    ROUNDED_BITS,
    TIMING_BITS,
    decode,
    decode_trial,
    encode,
    encode_trial,
)
from filter_zoo.comparisons.store.files import TRIAL_ARRAYS, dumps
from filter_zoo.comparisons.store.frames import decode_frame, encode_frame
from filter_zoo.comparisons.store.index import INDEX_NAME, TrialIndex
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


@pytest.mark.parametrize(("name", "bits"), [("snapshot_weights", ROUNDED_BITS), ("update_cpu", TIMING_BITS)])
def test_rounded_columns_keep_the_documented_relative_precision(name: str, bits: int) -> None:
    rng = np.random.default_rng(3)
    values = rng.lognormal(0.0, 5.0, 100_000) * rng.choice([-1.0, 1.0], 100_000)
    back = decode(*encode(name, values))
    relative = np.abs(back - values) / np.abs(values)
    # ``bits`` significant bits, rounded to nearest: at most half a unit in the last place, 2**-bits relative
    # (plus float32's own 2**-24 before rounding) ...
    assert relative.max() <= 2.0**-bits * (1 + 2.0**-12)
    assert relative.max() > 2.0**-bits / 2  # ... and not better: the rounding is what is stored
    assert back.dtype == np.float64


def test_infinities_and_nans_survive_and_exact_columns_are_exact() -> None:
    values = np.array([np.inf, -np.inf, np.nan, 0.0, 3e38, 1e-40, 0.3])
    back = decode(*encode("predict_wall", values))
    np.testing.assert_array_equal(back[:4], values[:4])
    assert np.isfinite(back[4]) and back[5] == pytest.approx(1e-40, rel=1e-2)
    times = np.arange(601) * 0.1 + 1e-13
    np.testing.assert_array_equal(decode(*encode("times", times)), times)
    counters = np.array([np.nan, 0.0, 3.0, 2.0**24 - 1])  # integers below 2**24: float32, exact
    np.testing.assert_array_equal(decode(*encode("diagnostics/updates", counters)), counters)


def test_means_and_truth_are_fixed_point_and_the_error_within_one_quantum(tmp_path: Path) -> None:
    original = trial(0)
    store = ResultsStore(tmp_path)
    store.save_trial(original)
    back = store.trial("tracking", "ekf", 0)
    np.testing.assert_array_equal(back.times, original.times)
    half = QUANTUM / 2 * (1 + 1e-9)
    assert np.abs(back.means - original.means).max() <= half
    assert np.abs(back.true_poses - original.true_poses).max() <= half
    assert np.abs((back.true_poses - back.means) - (original.true_poses - original.means)).max() <= 2 * half
    np.testing.assert_array_equal(back.diagnostics["beams_used"], original.diagnostics["beams_used"])
    assert np.isnan(back.predict_wall[0]) and back.snapshot_steps.tolist() == [0, ROWS - 1]
    # Only the arrays asked for are read.
    assert set(store.per_step("tracking", "ekf", 0, ("times", "means"))) == {"times", "means"}


def test_a_mean_that_is_not_finite_keeps_the_truth_exact() -> None:
    rng = np.random.default_rng(4)
    truth = rng.normal(0.0, 1.0, (20, 3))
    means = truth + 0.01
    means[5] = np.nan
    arrays = {"means": means, "true_poses": truth}
    members, layout = encode_trial(arrays)
    back = decode_trial(members.__getitem__, layout, ["means", "true_poses"])
    np.testing.assert_array_equal(back["true_poses"], truth)
    assert np.isnan(back["means"][5]).all()
    np.testing.assert_allclose(back["means"], means, rtol=2.0**-24, atol=0)  # float32 instead of fixed point


def _random_covariances(rng: np.random.Generator, count: int) -> np.ndarray:
    """Covariances from 1e-8 to 1e2 in variance, with correlations up to about 0.999."""
    deviations = np.exp(rng.uniform(np.log(1e-4), np.log(10.0), (count, 3)))
    factor = rng.normal(0.0, 1.0, (count, 3, 3))
    correlations = factor @ factor.transpose(0, 2, 1) + np.eye(3) * rng.choice([1e-2, 1.0], (count, 1, 1))
    scale = 1 / np.sqrt(np.diagonal(correlations, axis1=1, axis2=2))
    correlations *= scale[:, :, None] * scale[:, None, :]
    return correlations * deviations[:, :, None] * deviations[:, None, :]


def test_covariances_keep_the_documented_precision_and_stay_positive_definite() -> None:
    covs = _random_covariances(np.random.default_rng(5), 5_000)
    data, entry = encode("covs", covs)
    assert entry["codec"] == "correlation"
    back = decode(data, entry)
    np.testing.assert_array_equal(back, back.transpose(0, 2, 1))
    variances, stored = np.diagonal(covs, axis1=1, axis2=2), np.diagonal(back, axis1=1, axis2=2)
    assert np.abs(stored / variances - 1).max() <= COV_QUANTUM * (1 + 1e-3)  # exp(2 * quantum / 2) - 1
    products = np.sqrt(variances[:, :, None] * variances[:, None, :])
    assert (np.abs(back - covs) / products).max() <= 2 * COV_QUANTUM  # 2**-11 of sigma_i sigma_j
    assert np.linalg.eigvalsh(back).min(axis=1).min() > 0


def test_a_covariance_that_would_not_read_back_positive_definite_is_stored_as_rounded_entries() -> None:
    nearly_singular = np.array([[1.0, 1 - 1e-6, 0.0], [1 - 1e-6, 1.0, 0.0], [0.0, 0.0, 1.0]])
    for bad in (np.diag([1.0, 0.0, 1.0]), np.full((3, 3), np.nan), nearly_singular):
        covs = np.stack([np.eye(3), bad])
        data, entry = encode("covs", covs)
        assert entry.get("packed") and "codec" not in entry
        np.testing.assert_allclose(decode(data, entry), covs, rtol=2.0**-ROUNDED_BITS, atol=0)


def test_reading_the_figures_arrays_does_not_touch_the_other_group(tmp_path: Path) -> None:
    store = ResultsStore(tmp_path)
    original = trial(0)
    path = store.save_trial(original)
    with zipfile.ZipFile(path) as archive:
        members = {info.filename: archive.read(info) for info in archive.infolist()}
    others = "columns/others.npy"
    members[others] = members[others][:-40] + bytes(40)  # damaged: its xz stream no longer checks
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    fresh = ResultsStore(tmp_path)
    assert set(fresh.per_step("tracking", "ekf", 0, ("times", "covs"))) == {"times", "covs"}
    with pytest.raises(ValueError, match=r"run-0\.npz.*group 'others'"):
        fresh.per_step("tracking", "ekf", 0, ("update_cpu",))


def test_a_group_larger_than_its_layout_says_is_refused() -> None:
    members, layout = encode_trial({"times": np.zeros(10_000), "update_cpu": np.zeros(10)})
    layout["groups"]["figures"] = 100  # the stream holds 80,000 bytes; it is not inflated past 101
    with pytest.raises(ValueError, match="group 'figures' decompresses to other than the 100 bytes"):
        decode_trial(members.__getitem__, layout, ["times"])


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
    assert record["layout"] == {"in_file": True, "version": 3} and record["metrics"]
    fresh = ResultsStore(tmp_path)
    fresh.summary()  # the metadata now comes from the table's record
    back = fresh.per_step("tracking", "ekf", 0, ("covs", "true_poses"))
    direct = store.per_step("tracking", "ekf", 0, ("covs", "true_poses"))
    np.testing.assert_array_equal(back["true_poses"], direct["true_poses"])
    np.testing.assert_array_equal(back["covs"], direct["covs"])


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
    assert migrated.trial_meta("tracking", "ekf", 0)["layout"]["version"] == 3 and path.stat().st_size < before
    truth = migrated.trial("tracking", "ekf", 0).true_poses
    assert np.abs(truth - original.true_poses).max() <= QUANTUM / 2 * (1 + 1e-9)
    assert ResultsStore(tmp_path).migrate() == (0, 0)  # nothing left to do
    assert (tmp_path / INDEX_NAME).exists() and (tmp_path / "summary.csv").exists()


def _shuffled(values: np.ndarray) -> np.ndarray:
    data = np.ascontiguousarray(values)
    return np.ascontiguousarray(data.view(np.uint8).reshape(-1, data.dtype.itemsize).T).reshape(-1)


def test_a_file_of_the_one_member_per_array_layout_is_read_and_migrated(tmp_path: Path) -> None:
    original = trial(0)
    store = ResultsStore(tmp_path)
    path = store.trial_path("tracking", "ekf", 0)
    path.parent.mkdir(parents=True)
    # The previous version's file: one deflated, shuffled member per array, float32 (float64 truth and times).
    arrays = {name: np.asarray(getattr(original, name)) for name in TRIAL_ARRAYS}
    members, layout = {}, {}
    for name, values in arrays.items():
        stored = values if name in ("times", "true_poses", "snapshot_steps") else values.astype(np.float32)
        members[name] = _shuffled(stored)
        layout[name] = {"dtype": str(values.dtype), "shape": list(values.shape), "packed": False}
        layout[name] |= {"stored": str(stored.dtype), "stored_shape": list(values.shape)}
    meta = {"scenario": "tracking", "label": "ekf", "run": 0, "status": "ok", "error": "", "kidnap_step": -1}
    meta |= {"info": {"estimator": "ekf"}, "metrics": {"position_rmse": 0.25}, "diagnostics": {}, "layout": layout}
    np.savez_compressed(path, meta=np.array(json.dumps(meta)), **members)
    old = store.trial("tracking", "ekf", 0)
    np.testing.assert_array_equal(old.true_poses, original.true_poses)
    np.testing.assert_allclose(old.covs, original.covs, rtol=2.0**-24, atol=0)
    with store.lock():
        store.write_summary()
    # The table's record says which layout the file has, so migrate knows it from the table.
    assert ResultsStore(tmp_path).trial_meta("tracking", "ekf", 0)["layout"] == {"in_file": True, "version": 2}
    assert ResultsStore(tmp_path).migrate() == (0, 1)
    migrated = ResultsStore(tmp_path)
    assert migrated.summary()["position_rmse"].tolist() == [0.25]
    assert migrated.trial_meta("tracking", "ekf", 0)["layout"]["version"] == 3
    np.testing.assert_allclose(migrated.trial("tracking", "ekf", 0).means, original.means, rtol=0, atol=QUANTUM)


def test_figures_draw_at_most_the_stated_number_of_runs_evenly_spaced() -> None:
    assert drawn_runs([3, 5, 9]) == [3, 5, 9]
    runs = list(range(0, 2000, 2))
    drawn = drawn_runs(runs)
    assert len(drawn) == 200 and drawn[0] == 0 and drawn[-1] == 1998
    assert max(np.diff(drawn)) - min(np.diff(drawn)) <= 2  # evenly spaced, to one run either way
    assert drawn_runs(runs) == drawn  # the same for every estimator with these runs


def test_dumps_of_the_layout_is_plain_json() -> None:
    members, layout = encode_trial({"covs": np.tile(np.eye(3), (2, 1, 1)), "times": np.arange(2.0)})
    assert json.loads(dumps(layout)) == layout and layout["arrays"]["covs"]["stored_shape"] == [2, 6]
    assert layout["arrays"]["covs"]["codec"] == "correlation"
    assert all(data.dtype == np.uint8 for data in members.values())


def test_an_unchanged_directory_gives_the_stored_summary_and_any_change_rebuilds_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = ResultsStore(tmp_path)
    store.write_config({"root_seed": 0, "runs": 3, "scenarios": {}, "estimators": {}})
    for run in range(3):
        store.save_trial(trial(run))
        store.save_trial(trial(run, label="pf"))
    broken = store.trial_path("tracking", "ekf", 7)
    broken.write_bytes(b"PK\x03\x04 not a zip")
    with store.lock():
        store.write_summary()
    expected, skipped = store.summary(), store.skipped_files()
    assert len(expected) == 6 and len(skipped) == 1 and "run-7.npz" in skipped[0]

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("parsed a metadata record")

    monkeypatch.setattr(TrialIndex, "_parse_all", refuse)
    monkeypatch.setattr(TrialIndex, "meta", refuse)
    fresh = ResultsStore(tmp_path)
    assert fresh.summary().equals(expected)  # the stored frame: no record parsed, no trial file opened
    assert fresh.skipped_files() == skipped
    store.save_design({"looks": 1})  # sweep.json rewritten, but not the part the summary reads
    assert ResultsStore(tmp_path).summary().equals(expected)
    monkeypatch.undo()
    # A new bound, a rewritten sweep.json or a new trial each make the next reader rebuild the table.
    for change in (
        lambda: store.write_config({"root_seed": 1, "runs": 3, "scenarios": {}, "estimators": {}}),
        lambda: store.save_trial(trial(5)),
    ):
        change()
        monkeypatch.setattr(TrialIndex, "_parse_all", refuse)
        with pytest.raises(AssertionError, match="parsed a metadata record"):
            ResultsStore(tmp_path).summary()
        monkeypatch.undo()
    assert len(ResultsStore(tmp_path).summary()) == 7


def test_a_summary_frame_that_would_not_read_back_equal_is_not_stored() -> None:
    frame = pd.DataFrame({"scenario": ["a", "b"], "mixed": ["x", 1.5], "value": [1.0, 2.0]})
    assert encode_frame(frame, "key", {}) is None
    members = encode_frame(frame.drop(columns="mixed"), "key", {"x": "why"})
    assert members is not None
    decoded = decode_frame(members, "key")
    assert decoded is not None and decoded[0].equals(frame.drop(columns="mixed")) and decoded[1] == {"x": "why"}
    assert decode_frame(members, "another key") is None
