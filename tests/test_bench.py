"""``filter-zoo bench``: the table's shape, never a time (a benchmark is not a test).

One ``bench --quick`` run through the console entry point (``filter_zoo.reports.cli:main``)
is shared by the shape checks; it takes about 5-15 s depending on the load.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest

from filter_zoo.comparisons import bench
from filter_zoo.reports.cli import main

#: Rows each section must have, and the columns of its rows.
EXPECTED_ROWS = {
    "ray_casting": 2,
    "particle_filter": 3,
    "resampling": 10,
    "gaussian_filters": 6,
    "gaussian_split": 4,
    "simulator": 2,
    "sweep_scaling": 4,
    "log_import": 2,
}
EXPECTED_COLUMNS = {
    "ray_casting": {"caster", "rays", "median_ms", "cpu_ms", "rays_per_s", "speedup_vs_rayTestBatch"},
    "particle_filter": {
        "particles",
        "predict_ms",
        "update_ms",
        "step_ms",
        "step_cpu_ms",
        "us_per_particle",
        "resampled_every_step",
    },
    "resampling": {"particles", "scheme", "median_ms", "cpu_ms", "speedup", "speedup_cpu"},
    "gaussian_filters": {
        "filter",
        "variant",
        "step_us",
        "step_cpu_us",
        "ratio_to_bare_filterpy",
        "ratio_to_linear_model",
    },
    "gaussian_split": {
        "filter",
        "step_us",
        "step_cpu_us",
        "filterpy_cpu_us",
        "process_noise_cpu_us",
        "measurement_cpu_us",
        "safety_cpu_us",
        "safety_share_cpu",
    },
    "simulator": {"sensor", "steps", "median_ms", "cpu_ms", "steps_per_s"},
    "sweep_scaling": {"sweep", "workers", "trials", "wall_s", "cpu_s", "trials_per_min", "speedup"},
    "log_import": {"log", "scans", "import_s", "import_cpu_s"},
}
LABEL_COLUMNS = {"caster", "scheme", "filter", "variant", "sensor", "sweep", "log"}


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, dict]:
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    # capsys is function-scoped; a module-wide run captures by redirect instead.
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(["bench", "--quick", "--json", str(path)])
    return status, printed.getvalue(), json.loads(path.read_text(encoding="utf-8"))


def test_quick_bench_succeeds_and_prints_every_section(quick_run: tuple[int, str, dict]) -> None:
    status, printed, results = quick_run
    assert status == 0
    assert results["quick"] is True
    for name in bench.SECTIONS:
        assert results["sections"][name]["title"] in printed
    assert "\nTargets\n" in printed and "issue" not in printed.lower()
    assert results["machine"]["cpu"] in printed


def test_sections_have_the_promised_rows_and_columns(quick_run: tuple[int, str, dict]) -> None:
    sections = quick_run[2]["sections"]
    assert list(sections) == list(bench.SECTIONS)
    for name, rows in EXPECTED_ROWS.items():
        assert len(sections[name]["rows"]) == rows, name
        for row in sections[name]["rows"]:
            assert set(row) == EXPECTED_COLUMNS[name], name


def test_every_figure_is_a_positive_finite_number(quick_run: tuple[int, str, dict]) -> None:
    for name, section in quick_run[2]["sections"].items():
        for row in section["rows"]:
            for column, value in row.items():
                if column in LABEL_COLUMNS:
                    assert isinstance(value, str) and value, (name, column)
                elif isinstance(value, bool):
                    continue
                else:
                    assert isinstance(value, (int, float)) and math.isfinite(value) and value > 0, (name, column, value)
        for key, value in section["summary"].items():
            assert isinstance(value, float) and math.isfinite(value) and value >= 0, (name, key, value)


def test_rows_are_labelled_as_documented(quick_run: tuple[int, str, dict]) -> None:
    sections = quick_run[2]["sections"]
    assert [row["particles"] for row in sections["particle_filter"]["rows"]] == list(bench.PARTICLE_COUNTS)
    schemes = [(row["particles"], row["scheme"]) for row in sections["resampling"]["rows"]]
    assert schemes == [
        (count, scheme)
        for count in bench.RESAMPLING_COUNTS
        for scheme in ("rng.choice (baseline)", "systematic", "stratified", "residual", "multinomial")
    ]
    # Speed-ups are relative to the row that is their own baseline.
    assert sections["ray_casting"]["rows"][1]["speedup_vs_rayTestBatch"] == 1.0
    for column in ("speedup", "speedup_cpu"):
        baselines = [row[column] for row in sections["resampling"]["rows"] if row["scheme"].startswith("rng.choice")]
        assert baselines == [1.0, 1.0]
    assert [row["ratio_to_bare_filterpy"] for row in sections["gaussian_filters"]["rows"]][2::3] == [1.0, 1.0]
    assert [row["ratio_to_linear_model"] for row in sections["gaussian_filters"]["rows"]][1::3] == [1.0, 1.0]
    assert [row["sensor"] for row in sections["simulator"]["rows"]] == ["pybullet", "analytic"]
    assert [row["filter"] for row in sections["gaussian_split"]["rows"]] == ["ekf", "ukf", "ckf", "enkf"]
    sweeps = [(row["sweep"], row["workers"]) for row in sections["sweep_scaling"]["rows"]]
    assert sweeps == [(label, workers) for label in bench.SWEEPS for workers in (1, 2)]
    assert [row["speedup"] for row in sections["sweep_scaling"]["rows"]][::2] == [1.0, 1.0]


def test_the_sweep_breakdown_covers_every_part(quick_run: tuple[int, str, dict]) -> None:
    rows = quick_run[2]["sections"]["sweep_scaling"]["rows"]
    # --quick runs each sweep with one run: scenarios x estimators trials; the quick report plan (in the
    # summary) is 3 scenarios x 4 estimators plus one frontier particle count on tracking.
    assert [row["trials"] for row in rows] == [6, 6, 4, 4]
    summary = quick_run[2]["sections"]["sweep_scaling"]["summary"]
    assert summary["default_report_trials"] == 13 and summary["trials_per_min_default_report"] > 0
    summary = quick_run[2]["sections"]["sweep_scaling"]["summary"]
    for key in ("72", "16"):
        for part in ("simulate", "trial", "store_writes", "store_reads", "bounds", "summary", "other"):
            assert f"{key}_{part}_cpu_ms_per_trial" in summary
    assert summary["worker_cpu_before_task_s"] > 0


def test_the_forced_resampling_really_resampled_every_step(quick_run: tuple[int, str, dict]) -> None:
    assert all(row["resampled_every_step"] for row in quick_run[2]["sections"]["particle_filter"]["rows"])


def test_both_casters_agree_on_walls_and_surfaces(quick_run: tuple[int, str, dict]) -> None:
    # Not a time: the two casters' answers on the benchmark's own rays
    # (tests/test_world_scene.py measures the agreement in detail).
    summary = quick_run[2]["sections"]["ray_casting"]["summary"]
    assert summary["max_wall_difference_m"] <= 1e-9
    assert summary["surface_agreement"] >= 0.99


def test_targets_are_reported_with_their_figures(quick_run: tuple[int, str, dict]) -> None:
    targets = quick_run[2]["targets"]
    # 15 for the arena's casters, the filters and the sweeps (the default report's sweep among them); 4 for the
    # grid casters (rays/s and speed-up, two casters); 2 for the log imports (the synthetic bag, the shipped CARMEN log).
    assert len(targets) == 21
    for target in targets:
        assert set(target) == {"target", "measured", "bound", "met", "measured_cpu", "met_cpu"}
        assert isinstance(target["met"], bool) and isinstance(target["met_cpu"], bool)
        assert math.isfinite(target["measured"]) and math.isfinite(target["measured_cpu"])


def test_linear_measurement_is_affine_with_its_own_jacobian() -> None:
    matrix = bench.linear_matrix(5)
    model = bench.LinearMeasurement(matrix, 0.05**2)
    states = np.random.default_rng(0).normal(size=(4, 3))
    np.testing.assert_allclose(model.expected(states), states @ matrix.T + bench.LINEAR_OFFSET)
    value, jacobian = model.expected_and_jacobian(states[0])
    np.testing.assert_allclose(value, model.expected(states[:1])[0])
    step = 1e-6 * np.eye(3)
    numeric = np.stack([(model.expected(states[:1] + step[i])[0] - value) / 1e-6 for i in range(3)], axis=1)
    np.testing.assert_allclose(jacobian, numeric, atol=1e-6)
    np.testing.assert_allclose(model.variance, np.full(5, 0.05**2))


@pytest.mark.parametrize("arguments", [["--repeats", "0"], ["--repeats", "x"], ["--unknown"]])
def test_bad_options_exit_with_a_usage_error(arguments: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", *arguments]) == 2
    assert "error" in capsys.readouterr().err


def test_unwritable_json_path_fails_before_benchmarking(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "no-such-directory" / "bench.json"
    assert main(["bench", "--quick", "--json", str(missing)]) == 2
    captured = capsys.readouterr()
    assert "no-such-directory" in captured.err and "Targets" not in captured.out


def test_repeats_must_be_a_positive_integer() -> None:
    with pytest.raises(ValueError, match="repeats"):
        bench.run_benchmarks(quick=True, repeats=0)
