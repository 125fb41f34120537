"""No silent collisions or mixing: labels name files injectively, and a sweep's seed and runs are checked.

Labels that used to share one file (``a/b``, ``a_b`` and ``a?b`` were all ``a_b``) get one file each, and
directories written with the old names still read and are renamed by the next sweep; trials and
recordings carry the sweep's root seed and their run, so a lost ``sweep.json`` cannot let two seeds mix
and a recording copied over another run's is recognised.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import textwrap
from pathlib import Path

import pytest

from filter_zoo.comparisons.scenarios import SCENARIOS, Scenario
from filter_zoo.comparisons.store import ResultsStore, file_name, label_of
from filter_zoo.comparisons.store.names import MAX_NAME, legacy_name
from filter_zoo.comparisons.sweeps.runner import run_sweep
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.reports.cli import main

TAGS = ("a/b", "a_b", "a?b")


def short() -> Scenario:
    return dataclasses.replace(SCENARIOS["tracking"].with_duration(1.0), ray_caster="analytic")


@pytest.fixture
def tagged(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> list[EstimatorConfig]:
    """Three estimators whose labels differ only in characters the old names replaced by ``_``."""
    (tmp_path / "tagged_filter.py").write_text(
        textwrap.dedent(
            """
            from plugin_example import DeadReckoning

            class Tagged(DeadReckoning):
                description = "dead reckoning with a free-form tag"

                def __init__(self, model, *, noise_scale=1.0, tag=""):
                    super().__init__(model, noise_scale=noise_scale)
                    self.tag = tag
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    return [EstimatorConfig("tagged_filter:Tagged", {"tag": tag}) for tag in TAGS]


def test_labels_that_shared_a_file_name_get_one_file_each(tmp_path: Path, tagged: list[EstimatorConfig]) -> None:
    labels = [config.label for config in tagged]
    assert len({legacy_name(label) for label in labels}) == 1  # what lost four of six trials
    out = tmp_path / "out"
    store = run_sweep([short()], tagged, 2, 3, out, workers=1, progress=False)
    expected = {("tracking", label, run) for label in labels for run in (0, 1)}
    assert store.finished() == expected and len(store.summary()) == 6
    files = {path: path.read_bytes() for path in sorted((out / "trials").rglob("run-*.npz"))}
    assert len(files) == 6
    again = run_sweep([short()], list(reversed(tagged)), 2, 3, out, workers=1, progress=False)
    assert again.finished() == expected
    assert {path: path.read_bytes() for path in sorted((out / "trials").rglob("run-*.npz"))} == files
    for label in labels:
        assert again.trial("tracking", label, 1).label == label


def test_file_names_are_injective_and_reversible() -> None:
    labels = [
        "pf[particle_count=2000]",
        *(f"x[tag={tag}]" for tag in TAGS),
        "a%2Fb",
        "a%b",
        ".",
        "..",
        ".hidden",
        "x.",
        " x ",
        "x y",
        "é",
        "~",
        "a\\b",
        'a:b*c"d<e>f|g',
        "tab\there",
        "q" * 300,
        "q" * 299 + "r",
    ]
    names = [file_name(label) for label in labels]
    assert len(set(names)) == len(names)
    assert file_name("pf[particle_count=2000]") == "pf[particle_count=2000]"  # common labels keep their names
    for label, name in zip(labels, names):
        assert len(name) <= MAX_NAME and "/" not in name and "\\" not in name and not name.startswith(".")
        assert name not in (".", "..") and name[-1] not in ". "
        assert label_of(name) == label or (len(label) > MAX_NAME and label_of(name) is None), (label, name)
    with pytest.raises(ValueError, match="a label must be non-empty text"):
        file_name("")


def test_a_directory_written_with_the_old_names_still_reads_and_is_renamed(
    tmp_path: Path, tagged: list[EstimatorConfig]
) -> None:
    config = tagged[1]  # "a_b": its legacy name differs from its new one only by the ':' of the class path
    store = run_sweep([short()], [config], 1, 3, tmp_path, workers=1, progress=False)
    new = store.trial_path("tracking", config.label, 0)
    legacy = store.legacy_trial_path("tracking", config.label, 0)
    assert new != legacy
    content = new.read_bytes()
    legacy.parent.mkdir(parents=True)
    os.replace(new, legacy)
    new.parent.rmdir()
    reader = ResultsStore(tmp_path)
    assert reader.finished() == {("tracking", config.label, 0)} and reader.skipped_files() == []
    assert reader.trial("tracking", config.label, 0).label == config.label
    resumed = run_sweep([short()], [config], 1, 3, tmp_path, workers=1, progress=False)
    assert new.read_bytes() == content and not legacy.parent.exists()  # renamed, not recomputed
    assert resumed.finished() == {("tracking", config.label, 0)}


def test_labels_that_differ_only_in_case_are_refused(tmp_path: Path) -> None:
    run_sweep([short()], [EstimatorConfig("ekf", label="EKF-tuned")], 1, 3, tmp_path, workers=1, progress=False)
    with pytest.raises(ValueError, match=r"estimator labels 'EKF-tuned' and 'ekf-tuned' differ only in case"):
        run_sweep([short()], [EstimatorConfig("ekf", label="ekf-tuned")], 1, 3, tmp_path, workers=1, progress=False)


# ---------------------------------------------------------------- seeds and runs
RUN = ["run", "tracking", "--estimators", "ekf", "--duration", "1", "--ray-caster", "analytic", "--workers", "1"]


def files(folder: Path) -> dict[Path, bytes]:
    """Every file's bytes but the lock's (which holds the pid of its last holder)."""
    return {path: path.read_bytes() for path in sorted(folder.rglob("*")) if path.is_file() and path.name != ".lock"}


@pytest.mark.parametrize("keep", ["trials", "recordings only"])
def test_a_lost_sweep_json_does_not_let_another_seed_mix_in(
    keep: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([*RUN, "--runs", "2", "--seed", "5", "--out", str(tmp_path)]) == 0
    (tmp_path / "sweep.json").unlink()  # what the damage message of sweep.json suggests
    if keep == "recordings only":
        shutil.rmtree(tmp_path / "trials")
    before = files(tmp_path)
    capsys.readouterr()
    assert main([*RUN, "--runs", "3", "--seed", "6", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    kind, first = ("trial", "trials/tracking/ekf") if keep == "trials" else ("recording", "recordings/tracking")
    assert err == (
        f"filter-zoo: error: '{tmp_path}/{first}/run-0.npz': {kind} seed 5 but this sweep's seed is 6; "
        "use the same seed or another output directory\n"
    )
    assert files(tmp_path) == before  # refused before writing anything (the lock file is not in the tree)
    assert main([*RUN, "--runs", "3", "--seed", "5", "--out", str(tmp_path)]) == 0  # the same seed resumes


def test_a_recording_overwritten_with_another_runs_is_recognised_and_redone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = run_sweep([short()], [EstimatorConfig("ekf")], 2, 4, tmp_path, workers=1, progress=False)
    original = store.recording("tracking", 0)
    trial = store.trial("tracking", "ekf", 0)
    shutil.copy(store.recording_path("tracking", 1), store.recording_path("tracking", 0))
    with pytest.raises(
        ValueError,
        match=r"recording '.*/recordings/tracking/run-0\.npz' holds run 1 of scenario 'tracking', not what its "
        r"name says \(copied or overwritten\)$",
    ):
        ResultsStore(tmp_path).recording("tracking", 0)
    capsys.readouterr()
    resumed = run_sweep([short()], [EstimatorConfig("ekf")], 2, 4, tmp_path, workers=1, progress=False)
    assert "holds run 1 of scenario 'tracking'" in capsys.readouterr().err
    assert (tmp_path / "quarantine" / "recordings" / "tracking" / "run-0.npz").exists()
    assert resumed.recording("tracking", 0).equals(original)  # simulated again from its seed
    assert resumed.trial("tracking", "ekf", 0).same_estimates(trial)


def test_stored_files_carry_the_sweeps_seed_and_their_run(tmp_path: Path) -> None:
    store = run_sweep([short()], [EstimatorConfig("ekf")], 2, 4, tmp_path, workers=1, progress=False)
    assert store.recording("tracking", 1).extra["sweep"] == {"root_seed": 4, "scenario": "tracking", "run": 1}
    assert store.trial_meta("tracking", "ekf", 1)["info"]["root_seed"] == 4
