"""The README's recipe "Add a report section", followed from outside the package."""

from __future__ import annotations

import dataclasses
import types

import pytest

from filter_zoo.comparisons.scenarios import SCENARIOS
from filter_zoo.comparisons.sweeps.runner import run_sweep
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.reports.build import build_report
from filter_zoo.reports.page import Paragraph, Section
from filter_zoo.reports.sections import register_section, section_titles, sections, unregister_section


def _runs_per_estimator_section() -> types.ModuleType:
    """The recipe's module: ID, TITLE, ORDER and build(context)."""
    module = types.ModuleType("my_sections.runs")
    module.ID = "runs-per-estimator"
    module.TITLE = "Runs per estimator"
    module.ORDER = 25  # after the summary (20), before accuracy vs cost (30)

    def build(context):
        counts = context.summary.groupby("estimator")["run"].nunique()
        return Section(
            module.ID, module.TITLE, [Paragraph(f"{label}: {count} runs") for label, count in counts.items()]
        )

    module.build = build
    return module


@pytest.fixture
def registered():
    module = _runs_per_estimator_section()
    register_section(module)
    yield module
    unregister_section(module.ID)


def test_a_section_of_your_own_appears_where_its_order_puts_it(tmp_path, registered) -> None:
    ids = [spec.id for spec in sections()]
    assert ids.index("summary") < ids.index(registered.ID) < ids.index("accuracy-cost")
    scenario = dataclasses.replace(SCENARIOS["tracking"].with_duration(2.0), ray_caster="analytic")
    run_sweep([scenario], [EstimatorConfig("ekf")], 2, 0, tmp_path / "results", workers=1, progress=False)
    index = build_report(tmp_path / "results", tmp_path / "report", progress=False)
    page = index.read_text(encoding="utf-8")
    assert 'id="runs-per-estimator"' in page and "ekf: 2 runs" in page
    assert page.index('id="summary"') < page.index('id="runs-per-estimator"') < page.index('id="accuracy-cost"')
    number = list(section_titles()).index(registered.ID) + 1
    assert f"{number}. Runs per estimator" in page


def test_a_section_module_without_what_the_recipe_needs_is_refused() -> None:
    with pytest.raises(ValueError, match="ORDER"):
        register_section(types.ModuleType("incomplete"))
    taken = _runs_per_estimator_section()
    taken.ID = "summary"
    with pytest.raises(ValueError, match="taken"):
        register_section(taken)
