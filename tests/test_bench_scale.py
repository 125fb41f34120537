"""The store-scale case's growth fit, and the Dask case without Dask (both run only by name, not in --quick)."""

from __future__ import annotations

import sys

import pytest

from filter_zoo.comparisons import bench
from filter_zoo.comparisons.bench import scale
from filter_zoo.comparisons.bench.harness import BenchInputs


def test_the_fit_recovers_a_linear_growth_and_a_quadratic_one() -> None:
    a, b, k = scale._fits([1e3, 3e3, 1e4], [0.5 + 2e-3 * n for n in (1e3, 3e3, 1e4)])
    assert (a, b) == (pytest.approx(0.5), pytest.approx(2e-3))
    assert 0.8 < k < 1.0  # the constant bends the power law below 1 at small n
    assert scale._fits([1e3, 3e3, 1e4], [1e-6 * n**2 for n in (1e3, 3e3, 1e4)])[2] == pytest.approx(2.0)


def test_the_scale_cases_run_only_when_named() -> None:
    assert {"store_scale", "dask_sweep"} <= set(bench.SECTIONS)
    assert not {"store_scale", "dask_sweep"} & set(bench.QUICK_SECTIONS)
    with pytest.raises(ValueError, match="^case must be one of .*, got 'nope'$"):
        bench.run_benchmarks(quick=True, cases=["nope"])


def test_without_dask_the_case_says_so_in_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if not installed
    inputs = BenchInputs({"ray_poses": 2_000}, None, None)  # the case reads only the sizes before skipping
    result = scale.dask_sweep(inputs)
    assert result == {
        "title": "Dask sweep: skipped, dask[distributed] is not installed (pip install 'filter-zoo[dask]')",
        "rows": [],
        "summary": {},
    }
