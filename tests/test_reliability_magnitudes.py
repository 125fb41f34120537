"""Magnitudes are checked, not trusted: absurd geometry, resolutions and priors refused in one line, `simulate`
and `run` refusing alike, a prior off the map refused at reset, every trial failed is not success, and a
sweep starts no more workers than it can use."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from filter_zoo.comparisons.scenarios import SCENARIOS
from filter_zoo.comparisons.sweeps import executors
from filter_zoo.comparisons.sweeps.runner import run_sweep
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.estimators import GaussianPrior, Model, make
from filter_zoo.reports.cli import main
from filter_zoo.world.maps.grid import FREE, OCCUPIED, OccupancyGrid
from filter_zoo.world.maps.map_server import write_map_server
from filter_zoo.world.recording import Recording
from filter_zoo.world.simulation import simulate

RUN = ["--estimators", "ekf", "--runs", "1", "--duration", "1", "--ray-caster", "analytic", "--workers", "1"]

#: Scenario files whose magnitudes float64 cannot carry, and the line each must give.
ABSURD = {
    "centre-1e308": (
        '[arena]\ncentre = [1e308, 0.0]\ncylinders = []\n[start]\nkind = "uniform"\n',
        r"arena\.centre must be in \[-1e\+06, 1e\+06\] m, got \(1e\+308, 0\.0\)",
    ),
    "centre-1e15": (  # float64 spacing there is 0.125 m: positions quantised to the size of the robot
        '[arena]\ncentre = [1e15, 0.0]\ncylinders = []\n[start]\nkind = "uniform"\n',
        r"arena\.centre must be in \[-1e\+06, 1e\+06\] m, got \(1000000000000000\.0, 0\.0\)",
    ),
    "half-size-1e300": (
        "[arena]\nhalf_size = 1e300\ncylinders = []\n",
        r"arena\.half_size must be in \[0, 1e\+06\] m, got 1e\+300",
    ),
    "prior-std-1e200": (
        '[prior]\nkind = "gaussian"\nstd = [1e200, 1e200, 0.1]\n',
        r"prior\.std must be in \[1e-06, 1000\] \(m, m, rad\), got \(1e\+200, 1e\+200, 0\.1\)",
    ),
    "prior-std-1e-200": (
        '[prior]\nkind = "gaussian"\nstd = [1e-200, 0.1, 0.1]\n',
        r"prior\.std must be in \[1e-06, 1000\] \(m, m, rad\), got \(1e-200, 0\.1, 0\.1\)",
    ),
}


def refused(argv: list[str], out: Path, capsys: pytest.CaptureFixture[str]) -> str:
    capsys.readouterr()
    code = main([*argv, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2, captured
    assert captured.err.count("\n") == 1, captured.err
    assert not out.exists(), "a refused command must write nothing"
    return captured.err


@pytest.mark.parametrize("case", sorted(ABSURD))
def test_absurd_arena_and_prior_magnitudes_are_refused_before_any_trial(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text, expected = ABSURD[case]
    scenario = tmp_path / f"{case}.toml"
    scenario.write_text(f'name = "{case}"\n{text}')
    err = refused(["run", str(scenario), *RUN], tmp_path / "out", capsys)
    assert re.search(rf"{case}\.toml: .*{expected}", err), err


def _map_files(folder: Path, resolution: str = "0.1", origin: str = "[0.0, 0.0, 0.0]") -> Path:
    cells = np.full((40, 40), FREE, dtype=np.int8)
    cells[[0, -1], :] = OCCUPIED
    cells[:, [0, -1]] = OCCUPIED
    path = write_map_server(OccupancyGrid(cells, 0.1), folder / "room.yaml")
    path.write_text(
        f"image: room.pgm\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return path


@pytest.mark.parametrize(
    "changes, expected",
    [
        ({"resolution": "1.0e+300"}, r"grid\.resolution must be in \[0\.0001, 100\] m, got 1e\+300"),
        ({"origin": "[1.0e+308, 0.0, 0.0]"}, r"grid\.origin must be in \[-1e\+06, 1e\+06\] m, got \(1e\+308, 0\.0\)"),
    ],
    ids=["resolution", "origin"],
)
def test_a_map_file_with_absurd_geometry_is_refused(
    changes: dict[str, str], expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _map_files(tmp_path, **changes)
    scenario = tmp_path / "room.toml"
    scenario.write_text('name = "room"\n[map]\nfile = "room.yaml"\n[start]\nkind = "uniform"\n')
    err = refused(["run", str(scenario), *RUN], tmp_path / "out", capsys)
    assert re.search(rf"room\.yaml: {expected}", err), err


def test_simulate_refuses_what_run_refuses(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "too-fast.toml"
    scenario.write_text('name = "too-fast"\n[controller]\ntype = "constant"\nu = 1e308\n')
    line = "scenario 'too-fast': controller.u=1e+308, controller.w=0.0 overflow over 2.0 s; use physical speeds"
    options = ["--estimators", "ekf", "--runs", "1", "--duration", "2", "--ray-caster", "analytic", "--workers", "1"]
    run = refused(["run", str(scenario), *options], tmp_path / "o", capsys)
    simulated = refused(["simulate", str(scenario), "--duration", "2"], tmp_path / "rec.npz", capsys)
    assert line in run and line in simulated


@pytest.mark.parametrize("name", ["pf", "pf-seed", "amcl", "ekf", "ukf", "enkf"])
def test_a_gaussian_prior_centred_off_the_map_is_refused_at_reset(name: str) -> None:
    estimator = make(name, Model())
    rng = np.random.default_rng(0)
    estimator.reset(GaussianPrior([0.0, 0.0, 0.0], np.diag([0.01, 0.01, 0.01])), rng)
    before = estimator.estimate()
    off = GaussianPrior([10.0, 10.0, 0.0], np.diag([0.01, 0.01, 0.01]))  # the 4 m arena is [-2, 2] x [-2, 2]
    with pytest.raises(
        ValueError,
        match=r"^prior\.mean \[10\.0, 10\.0, 0\.0\] is outside the map's bounds x in \[-2, 2\], y in \[-2, 2\] "
        r"\(by more than 6 prior standard deviations\)$",
    ):
        estimator.reset(off, rng)
    after = estimator.estimate()  # refused before any state changed
    np.testing.assert_array_equal(before.mean, after.mean)
    np.testing.assert_array_equal(before.cov, after.cov)
    # A mean a little past a wall, as a scenario's prior (the true start plus a draw from the prior) can be.
    estimator.reset(GaussianPrior([2.2, 0.0, 0.0], np.diag([0.01, 0.01, 0.01])), rng)


def test_a_recording_whose_times_are_a_column_is_refused_on_load(tmp_path: Path) -> None:
    recording = simulate(duration=1.0, start=(-1.0, -1.0, 0.0), ray_caster="analytic", seed=2)
    path = recording.save(tmp_path / "good.npz")
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    arrays["times"] = arrays["times"][:, None]  # (K+1, 1): loaded, then run raised TypeError, export broadcast
    np.savez(tmp_path / "column.npz", **arrays)
    with pytest.raises(ValueError, match=r"is unreadable: recording\.times must have shape \(K\+1,\), got \(11, 1\)$"):
        Recording.load(tmp_path / "column.npz")


def test_run_fails_when_every_trial_it_asked_for_failed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "broken_filter.py").write_text(
        textwrap.dedent(
            """
            from filter_zoo.estimators.interface import Estimate, Estimator

            class Broken(Estimator):
                description = "fails at its first update"

                def _reset(self, prior):
                    self._moments = prior.moments(self.model.arena)

                def _predict(self, u, w, dt):
                    pass

                def _update(self, ranges):
                    raise RuntimeError("broken on purpose")

                def _estimate(self):
                    return Estimate(*self._moments)
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "out"
    argv = ["run", "tracking", "--estimators", "broken_filter:Broken", "--runs", "2", "--duration", "1"]
    code = main([*argv, "--ray-caster", "analytic", "--workers", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1, err
    assert err.strip().endswith(
        "every one of the 2 trials asked for failed (kept in "
        f"{out}); the first, tracking/broken_filter:Broken/run 0: RuntimeError: broken on purpose"
    )
    assert len(list((out / "trials").rglob("run-*.npz"))) == 2  # kept, with their tracebacks


def test_workers_are_capped_by_the_trials_and_the_cores(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cores = __import__("os").cpu_count() or 1
    assert executors.worker_count(1000) == executors.WORKERS_PER_CORE * cores
    assert executors.worker_count(1000, tasks=3) == min(3, executors.WORKERS_PER_CORE * cores)
    assert executors.worker_count(None, tasks=0) == 1
    with pytest.raises(ValueError, match="workers must be >= 1, got 0"):
        executors.worker_count(0)

    def no_pool(*args: object, **kwargs: object) -> None:
        raise AssertionError("one trial must not start a process pool")

    monkeypatch.setattr(executors, "ProcessPoolExecutor", no_pool)
    scenario = SCENARIOS["tracking"].with_duration(1.0)
    store = run_sweep([scenario], [EstimatorConfig("ekf")], 1, 0, tmp_path, workers=1000, progress=False)
    assert store.finished() == {("tracking", "ekf", 0)}
