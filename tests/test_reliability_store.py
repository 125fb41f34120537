"""A results store that heals and locks: damaged files quarantined and redone, one writer, one key per estimator."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from filter_zoo.comparisons.scenarios import SCENARIOS, Scenario
from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.comparisons.sweeps.runner import run_sweep, update_bounds
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, TrialResult
from filter_zoo.reports.cli import main
from filter_zoo.world.recording import Recording

ESTIMATORS = [EstimatorConfig("ekf"), EstimatorConfig("pf", {"particle_count": 100})]
PF = "pf[particle_count=100]"


def short(name: str = "tracking", duration: float = 2.0) -> Scenario:
    return dataclasses.replace(SCENARIOS[name].with_duration(duration), ray_caster="analytic")


def sweep(out: Path, runs: int = 2, estimators: list[EstimatorConfig] | None = None) -> ResultsStore:
    return run_sweep([short()], estimators or ESTIMATORS, runs, 4, out, workers=1, progress=False)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> ResultsStore:
    return sweep(tmp_path_factory.mktemp("reference"))


def assert_same(store: ResultsStore, reference: ResultsStore) -> None:
    assert store.finished() == reference.finished()
    for key in reference.finished():
        assert store.trial(*key).same_estimates(reference.trial(*key)), key


@pytest.mark.parametrize("damage", [b"", b"garbage" * 20, None], ids=["empty", "garbage", "truncated"])
def test_a_damaged_trial_is_skipped_by_the_report_quarantined_and_redone(
    tmp_path: Path, reference: ResultsStore, damage: bytes | None, capsys: pytest.CaptureFixture[str]
) -> None:
    store = sweep(tmp_path)
    path = store.trial_path("tracking", PF, 1)
    path.write_bytes(path.read_bytes()[:300] if damage is None else damage)

    reader = ResultsStore(tmp_path)
    summary = reader.summary()
    assert len(summary) == 3 and (PF, 1) not in set(zip(summary["estimator"], summary["run"]))
    (line,) = reader.skipped_files()
    assert line.startswith(f"skipped trial file {str(path)!r} is unreadable: ") and "\n" not in line
    assert len(reader.aggregate()) == 2

    capsys.readouterr()
    resumed = sweep(tmp_path)
    err = capsys.readouterr().err
    quarantined = tmp_path / "quarantine" / "trials" / "tracking" / PF / "run-1.npz"
    assert f"warning: trial file {str(path)!r} is unreadable" in err
    assert f"moved to {str(quarantined)!r} and will be redone" in err
    assert quarantined.exists() and path.exists()
    assert_same(resumed, reference)
    assert resumed.skipped_files() == [] and not list(tmp_path.rglob("*.tmp"))


def test_a_damaged_recording_is_quarantined_and_simulated_again(
    tmp_path: Path, reference: ResultsStore, capsys: pytest.CaptureFixture[str]
) -> None:
    store = sweep(tmp_path)
    path = store.recording_path("tracking", 0)
    path.write_bytes(b"PK\x03\x04 not really")
    for label in ("ekf", PF):  # its trials must be redone on the new recording, so they go too
        store.trial_path("tracking", label, 0).unlink()
    capsys.readouterr()
    resumed = sweep(tmp_path)
    assert f"recording {str(path)!r} is unreadable" in capsys.readouterr().err
    assert (tmp_path / "quarantine" / "recordings" / "tracking" / "run-0.npz").read_bytes() == b"PK\x03\x04 not really"
    assert resumed.recording("tracking", 0).equals(reference.recording("tracking", 0))
    assert_same(resumed, reference)


def test_a_lost_recording_whose_trials_are_kept_is_simulated_again(tmp_path: Path, reference: ResultsStore) -> None:
    store = sweep(tmp_path)
    store.recording_path("tracking", 1).write_bytes(b"")
    resumed = sweep(tmp_path)
    assert resumed.recording("tracking", 1).equals(reference.recording("tracking", 1))
    assert resumed.bound("tracking").runs == 2
    np.testing.assert_array_equal(resumed.bound("tracking").covariance, reference.bound("tracking").covariance)
    assert_same(resumed, reference)


def test_a_trial_copied_under_another_name_gives_no_duplicate_row(tmp_path: Path) -> None:
    store = sweep(tmp_path)
    copy = store.trial_path("tracking", "ekf", 7)
    shutil.copy(store.trial_path("tracking", "ekf", 0), copy)
    shutil.copytree(tmp_path / "trials" / "tracking" / "ekf", tmp_path / "trials" / "tracking" / "ukf")
    reader = ResultsStore(tmp_path)
    summary = reader.summary()
    assert len(summary) == 4 and not summary.duplicated(["scenario", "estimator", "run"]).any()
    assert set(summary["estimator"]) == {"ekf", PF} and set(summary["run"]) == {0, 1}
    skipped = reader.skipped_files()
    assert len(skipped) == 4  # run-7 and the three files of the copied folder
    assert any(
        f"{str(copy)!r} holds scenario 'tracking', estimator 'ekf', run 0, not what its name says" in s for s in skipped
    )
    sweep(tmp_path)  # resuming moves them aside
    assert not copy.exists() and (tmp_path / "quarantine" / "trials" / "tracking" / "ekf" / "run-7.npz").exists()


@pytest.mark.parametrize(
    "content, problem",
    [
        (b"{ not json", "Expecting property name"),
        (b"\xff\xfe\x00garbage", "codec can't decode"),
        (b"[1, 2]", "not a JSON object but list"),
        (b'{"root_seed": "4", "runs": 2, "scenarios": {}, "estimators": {}}', "root_seed must be an integer"),
        (b'{"root_seed": 4, "runs": 2, "scenarios": 3, "estimators": {}}', "scenarios must map names to tables"),
        (b"[" * 100000, "recursion"),
    ],
    ids=["syntax", "not-utf8", "list", "seed-type", "scenarios-type", "deep"],
)
def test_a_damaged_sweep_json_is_named_with_how_to_recover(
    tmp_path: Path, content: bytes, problem: str, capsys: pytest.CaptureFixture[str]
) -> None:
    store = sweep(tmp_path, runs=1)
    store.config_path.write_bytes(content)
    before = sorted(p for p in tmp_path.rglob("*") if p.is_file())
    with pytest.raises(ValueError, match=rf"^'{tmp_path}/sweep.json' is damaged \(.*{problem}") as caught:
        store.config()
    assert "move it aside and re-run the sweep's command" in str(caught.value)
    code = main(
        ["run", "tracking", "--estimators", "ekf", "--runs", "1", "--seed", "4", "--duration", "2"]
        + ["--ray-caster", "analytic", "--workers", "1", "--out", str(tmp_path)]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and f"'{tmp_path}/sweep.json' is damaged" in err
    assert sorted(p for p in tmp_path.rglob("*") if p.is_file()) == before  # nothing written or removed


def test_one_writer_at_a_time_and_a_dead_holders_lock_is_taken_over(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = sweep(tmp_path, runs=1)
    in_flight = tmp_path / "trials" / "tracking" / "ekf" / ".run-1.npz.abc.tmp"
    with ResultsStore(tmp_path).lock():
        in_flight.write_bytes(b"a live sweep's half-written file")
        holder = (tmp_path / ".lock").read_text()
        assert holder == f"pid {os.getpid()} on host {os.uname().nodename}\n"
        with pytest.raises(
            ValueError, match=rf"^'{tmp_path}' is being written by another sweep \(pid {os.getpid()} on host"
        ):
            sweep(tmp_path, runs=2)
        code = main(
            ["run", "tracking", "--estimators", "ekf", "--runs", "2", "--seed", "4", "--duration", "2"]
            + ["--ray-caster", "analytic", "--workers", "1", "--out", str(tmp_path)]
        )
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "is being written by another sweep (pid" in err
        assert in_flight.exists(), "the refused runs must not touch the live run's temporary files"
        assert store.finished() == {("tracking", "ekf", 0), ("tracking", PF, 0)}
    # The holder is gone (its lock released with it): the next run takes over and clears its leftovers.
    (tmp_path / ".lock").write_text("pid 999999 on host elsewhere\n")
    resumed = sweep(tmp_path, runs=2)
    assert len(resumed.finished()) == 4 and not in_flight.exists()
    assert (tmp_path / ".lock").read_text().startswith(f"pid {os.getpid()} ")


def test_one_estimator_under_two_spellings_is_one_estimator(tmp_path: Path) -> None:
    spellings = ["ekf", "ekf:truncate=True", "pf:resampler=systematic,particle_count=100", "pf:particle_count=100"]
    configs = [EstimatorConfig.parse(text) for text in spellings]
    assert [c.label for c in configs] == ["ekf", "ekf", PF, PF]
    assert len({c.spec for c in configs}) == 2
    assert configs[2].spec == (
        "pf[particle_count=100,progressive_ess=0.05,regularise=True,resample_threshold=0.5,resampler=systematic,"
        "wide_ess=0.5,wide_particle_count=10000,wide_spread=0.5]"
    )
    store = sweep(tmp_path, runs=1, estimators=configs)
    sweep(tmp_path, runs=1, estimators=[EstimatorConfig("ekf", {"truncate": True})])
    summary = store.summary()
    assert sorted(summary["estimator"]) == ["ekf", PF]
    assert sorted(summary["estimator_spec"]) == sorted({c.spec for c in configs})
    entry = store.config()["estimators"][PF]
    # The first spelling given is the one on record (with the estimator's tags, for reports).
    assert entry.pop("tags")["family"] == "particle"
    assert entry == {"name": "pf", "params": configs[2].params, "label": PF, "spec": configs[2].spec}
    info = store.trial("tracking", PF, 0).info
    assert info["spec"] == configs[2].spec and info["class"].endswith(":ParticleFilter")


def test_the_bound_is_over_the_recordings_the_trials_used(tmp_path: Path) -> None:
    store = sweep(tmp_path, runs=3)
    before = store.bound("tracking")
    ratios = store.summary()["rmse_to_bound"].to_numpy()
    again = sweep(tmp_path, runs=2)  # fewer runs on the same directory
    after = again.bound("tracking")
    assert before.runs == after.runs == 3
    np.testing.assert_array_equal(before.covariance, after.covariance)
    np.testing.assert_array_equal(again.summary()["rmse_to_bound"].to_numpy(), ratios)


def test_a_bound_that_overflows_is_dropped_and_the_summary_still_written(tmp_path: Path) -> None:
    scenario = short()
    store = sweep(tmp_path, runs=1)
    recording = store.recording("tracking", 0)
    fast = dataclasses.replace(recording, executed=np.full_like(recording.executed, 1e200))
    store.recording_path("tracking", 0).unlink()
    store.save_recording("tracking", 0, fast)
    problems = update_bounds(store, [scenario])
    assert len(problems) == 1 and problems[0].startswith("no Cramer-Rao bound for scenario 'tracking' (")
    assert not store.has_bound("tracking")
    store.write_summary()
    assert store.summary()["rmse_to_bound"].isna().all()


def test_trial_results_keep_what_a_report_needs_without_importing(tmp_path: Path) -> None:
    store = sweep(tmp_path, runs=1)
    with np.load(store.trial_path("tracking", PF, 0), allow_pickle=False) as data:
        meta = json.loads(data["meta"].tobytes())  # UTF-8 JSON: plain numpy and json read it
    assert meta["label"] == PF and meta["info"]["estimator"] == "pf"
    assert meta["info"]["params"] == {"particle_count": 100}
    assert isinstance(store.trial("tracking", PF, 0), TrialResult)
    assert isinstance(store.recording("tracking", 0), Recording)


def test_a_forked_child_does_not_keep_the_results_lock(tmp_path):
    """A sweep's forked workers drop their copy of the lock, so a killed sweep's lock dies with the sweep."""
    import os
    import signal

    from filter_zoo.comparisons.store import ResultsStore

    store = ResultsStore(tmp_path / "results")
    ready, started = os.pipe()
    with store.lock():
        child = os.fork()
        if child == 0:  # the child says it runs (its fork handlers have run), then idles until killed
            os.write(started, b"x")
            signal.pause()
            os._exit(0)
    assert os.read(ready, 1) == b"x"
    os.close(ready)
    os.close(started)
    # The parent has released the lock while the child lives on: another holder must get it.
    try:
        with ResultsStore(tmp_path / "results").lock():
            pass
    finally:
        os.kill(child, signal.SIGKILL)
        os.waitpid(child, 0)
