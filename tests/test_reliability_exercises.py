"""Damaged exercise files and recordings are handled like trials: capped, checked, named, quarantined.

A report skips what is damaged and says so (on stderr and on the page), ``filter-zoo exercises`` moves
it to ``quarantine/`` and computes it again, and takes the directory's lock while it writes; a full
disk names the file and leaves no figure behind.
"""

from __future__ import annotations

import dataclasses
import errno
import io
import json
import re
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from filter_zoo.comparisons.exercises import read_exercises, run_exercises
from filter_zoo.comparisons.scenarios import SCENARIOS
from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.comparisons.sweeps.runner import run_sweep
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.reports.cli import main
from filter_zoo.world import files

SETTINGS = {
    "exercise1": {"duration": 10.0, "u": 1.0},
    "exercise2": {"seeds": 2, "duration": 5.0, "noise_levels": (0.01, 0.05), "root_seed": 2},
    "exercise3": {"runs": 2, "extra_runs": 1, "duration": 5.0, "root_seed": 3},
}


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small sweep (2 runs of 2 s) with the exercises beside it."""
    path = tmp_path_factory.mktemp("results")
    scenario = dataclasses.replace(SCENARIOS["tracking"].with_duration(2.0), ray_caster="analytic")
    estimators = [EstimatorConfig("ekf"), EstimatorConfig("pf", {"particle_count": 100})]
    run_sweep([scenario], estimators, 2, 4, path, workers=1, progress=False)
    run_exercises(path, SETTINGS, workers=1)
    return path


@pytest.fixture
def copy(results: Path, tmp_path: Path) -> Path:
    target = tmp_path / "results"
    shutil.copytree(results, target)
    return target


def _huge(path: Path) -> None:
    # A tiny file announcing a (100000, 80000) float array: 59.6 GiB if believed.
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (100000, 80000)})
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("times.npy", header.getvalue())


def _arrays(path: Path, **changes: object) -> None:
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    arrays.update(changes)
    np.savez(path, **{name: value for name, value in arrays.items() if value is not None})


def _json(path: Path, change: Callable[[dict], object]) -> None:
    path.write_text(json.dumps(change(json.loads(path.read_text()))))


def _first(folder: Path, pattern: str) -> Path:
    return sorted(folder.glob(pattern))[0]


#: (exercise, file pattern under DIR/exercises, damage, what the line must say)
VARIANTS: dict[str, tuple[int, str, Callable[[Path], None], str]] = {
    "truncated": (1, "integration/continuous_Euler_*.npz", lambda p: p.write_bytes(p.read_bytes()[:200]), "zip"),
    "huge-header": (1, "integration/reference_continuous_*.npz", _huge, "above the cap of"),
    "pickled": (
        1,
        "integration/continuous_RK4_*.npz",
        lambda p: _arrays(p, states=np.array([{"a": 1}], dtype=object)),
        "pickled data",
    ),
    "missing-array": (
        1,
        "integration/1-Hz-loop_RK4_*.npz",
        lambda p: _arrays(p, states=None),
        "missing array 'states'",
    ),
    "wrong-shape": (
        1,
        "integration/1-Hz-loop_Euler_*.npz",
        lambda p: _arrays(p, states=np.zeros((3, 2))),
        "array 'states' has shape (3, 2), which does not fit the file's others",
    ),
    "deep-json": (2, "control/runs/Braitenberg_*.json", lambda p: p.write_text("[" * 100000), "recursion"),
    "json-list": (2, "control/runs/rule-based_*.json", lambda p: p.write_text("[1, 2]"), "not a JSON object but list"),
    "not-utf8": (2, "control/runs/Braitenberg_*.json", lambda p: p.write_bytes(b"\xff\xfe{}"), "can't decode byte"),
    "missing-key": (
        2,
        "control/runs/rule-based_*.json",
        lambda p: _json(p, lambda row: {k: v for k, v in row.items() if k != "collisions"}),
        "missing key 'collisions'",
    ),
    "other-run": (
        2,
        "control/runs/rule-based_*.json",
        lambda p: _json(p, lambda row: {**row, "seed": 7}),
        "holds 'rule-based' seed 7 at sigma 0.01 of root seed 2, not what its name says",
    ),
    "path-garbage": (2, "control/path_Braitenberg_*.npz", lambda p: p.write_bytes(b"PK\x03\x04 no"), "is unreadable"),
    "copied-trial": (
        3,
        "localisation/origin/pf-seed-particle_count=100-_*-0.npz",
        lambda p: shutil.copy(p.with_name(p.name.replace("-0.npz", "-1.npz")), p),
        "holds run 1 of seed 3, not what its name says",
    ),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_a_damaged_exercise_file_is_named_and_only_its_exercise_left_out(copy: Path, variant: str) -> None:
    exercise, pattern, damage, expected = VARIANTS[variant]
    path = _first(copy / "exercises", pattern)
    damage(path)
    stored, skipped = read_exercises(copy)
    assert stored is not None
    parts = {1: stored.one, 2: stored.two, 3: stored.three}
    assert [number for number, part in parts.items() if part is None] == [exercise]
    (line,) = skipped
    assert line.startswith(f"Exercise {exercise} was skipped: exercise ") and "\n" not in line, line
    assert str(path) in line and expected in line, line


def test_a_damaged_settings_file_skips_the_exercises_and_is_replaced(copy: Path, capsys: pytest.CaptureFixture) -> None:
    settings = copy / "exercises" / "settings.json"
    text = settings.read_text()
    _json(settings, lambda data: {**data, "exercise1": 3})
    stored, skipped = read_exercises(copy)
    assert stored == (None, None, None)
    assert skipped == [
        f"the exercises were skipped: exercise file {str(settings)!r} is damaged: exercise1 must be a table of settings"
    ]
    settings.write_text(text)
    _json(settings, lambda data: {**data, "exercise1": {"bogus": 1}})
    stored, skipped = read_exercises(copy)
    assert stored.one is None and stored.two is not None and "unexpected keyword argument 'bogus'" in skipped[0]
    settings.write_text("[")
    run_exercises(copy, SETTINGS, workers=1)
    assert f"exercise file {str(settings)!r} is damaged" in capsys.readouterr().err
    assert (copy / "quarantine" / "exercises" / "settings.json").read_text() == "["
    assert read_exercises(copy)[1] == []


def _contents(folder: Path) -> dict[str, object]:
    """Each exercise file's contents (arrays but the CPU time, which differs between runs), by relative path."""
    contents: dict[str, object] = {}
    for path in sorted(folder.rglob("*.*")):
        if path.suffix == ".json":
            contents[str(path.relative_to(folder))] = json.loads(path.read_text())
        elif path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                contents[str(path.relative_to(folder))] = {
                    name: data[name].tolist() for name in data.files if name != "cpu_seconds"
                }
    return contents


def test_exercises_quarantines_every_damaged_file_and_computes_it_again(
    copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = copy / "exercises"
    original = _contents(folder)
    damaged = {}
    for variant, (_, pattern, damage, _) in VARIANTS.items():
        path = next(p for p in sorted(folder.glob(pattern)) if p not in damaged.values())
        damage(path)
        damaged[variant] = path
    capsys.readouterr()
    run_exercises(copy, SETTINGS, workers=1)
    err = capsys.readouterr().err
    for variant, path in damaged.items():
        relative = path.relative_to(folder)
        assert f"exercise file {str(path)!r} is damaged" in err or f"recording {str(path)!r}" in err, variant
        assert (copy / "quarantine" / "exercises" / relative).exists(), variant
    assert {name: value for name, value in _contents(folder).items() if name in original} == original
    assert read_exercises(copy)[1] == []


def test_exercises_refuses_a_directory_a_sweep_holds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with ResultsStore(tmp_path).lock():
        code = main(["exercises", str(tmp_path), "--quick"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "is being written by another sweep (pid" in err
    assert not (tmp_path / "exercises").exists()


def test_the_report_skips_damaged_recordings_and_exercise_files_and_names_them(
    copy: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = ResultsStore(copy)
    recordings = [store.recording_path("tracking", run) for run in (0, 1)]
    for path in recordings:  # whichever run is drawn, its recording is truncated
        path.write_bytes(path.read_bytes()[:500])
    run_file = _first(copy / "exercises", "control/runs/Braitenberg_*.json")
    run_file.write_text("[1, 2]")
    out = tmp_path / "report"
    capsys.readouterr()
    assert main(["report", str(copy), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if line.startswith("filter-zoo: warning: ")]
    expected = [
        f"skipped recording {str(recordings[0])!r} is unreadable",
        f"Exercise 2 was skipped: exercise file {str(run_file)!r} is damaged: not a JSON object but list",
    ]
    for text in expected:
        assert any(text in line for line in warnings), (text, warnings)
    page = (out / "index.html").read_text()
    assert "damaged file(s) were skipped" in page and "Exercises not shown" in page
    assert re.search(r"Exercise 2 was skipped: exercise file .*control/runs/Braitenberg", page)


# ---------------------------------------------------------------- a full disk
def _full_disk(*args: object, **kwargs: object) -> None:
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_names_the_file_and_leaves_no_temporary(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(files.os, "fsync", _full_disk)
    target = tmp_path / "trial.npz"
    with pytest.raises(OSError, match=rf"^\[Errno 28\] No space left on device: '{re.escape(str(target))}'$"):
        files.atomic_write(target, lambda stream: stream.write(b"data"))
    assert list(tmp_path.iterdir()) == []


def test_a_report_that_fills_the_disk_names_the_file_and_leaves_no_figure(
    results: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import matplotlib.figure

    savefig = matplotlib.figure.Figure.savefig
    written: list[Path] = []

    def savefig_until_full(self: matplotlib.figure.Figure, path: object, *args: object, **kwargs: object) -> None:
        written.append(Path(str(path)))
        if len(written) == 3:  # two figures are on disk when the third finds it full, half written
            Path(str(path)).write_bytes(b"\x89PNG half")
            raise OSError(errno.ENOSPC, "No space left on device")
        savefig(self, path, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig_until_full)
    out = tmp_path / "report"
    out.mkdir()
    (out / "earlier.txt").write_text("a file the user keeps here")
    assert main(["report", str(results), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"filter-zoo: error: [Errno 28] No space left on device: '{out / written[-1].name}'\n"
    assert sorted(path.name for path in out.iterdir()) == ["earlier.txt"]
