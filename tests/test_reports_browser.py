"""The report renders in headless Chromium (skipped where Chromium is not installed)."""

from __future__ import annotations

from pathlib import Path

import pytest
from headless_chromium import dump_dom, require_chromium

from filter_zoo.reports.figures import FigureWriter, new_figure
from filter_zoo.reports.formatting import table_from_frame
from filter_zoo.reports.page import Block, Paragraph, Section
from filter_zoo.reports.render import make_footer, render


@pytest.fixture(autouse=True)
def _browser_present() -> None:
    require_chromium("the report's HTML is still checked by tests/test_reports.py")


def _page(tmp_path: Path) -> Path:
    import pandas as pd

    writer = FigureWriter(tmp_path)
    figure, ax = new_figure()
    ax.plot([0, 1], [0, 1], label="line")
    ax.set_xlabel("x (m)")
    saved = writer.save(figure, "line", "A line.")
    table = table_from_frame(
        "demo",
        pd.DataFrame({"estimator": ["a", "b"], "rmse": [0.1, 0.2]}),
        key="estimator",
        best={"rmse": "min"},
        text_columns=("estimator",),
    )
    section = Section(
        "summary", "Summary", [Paragraph("Hello <report> & friends")], [Block("Demo", tables=[table], figures=[saved])]
    )
    return render(
        tmp_path / "index.html",
        title="browser check",
        intro="intro",
        sections=[section],
        footer=make_footer(["filter-zoo", "report"], 1, ["line.png"]),
    )


def test_report_renders_in_headless_chromium(tmp_path):
    result = dump_dom(_page(tmp_path))
    assert result.returncode == 0, result.stderr
    dom = result.stdout
    assert 'id="summary"' in dom and 'id="reproducibility"' in dom
    assert "Hello &lt;report&gt; &amp; friends" in dom
    assert 'class="best"' in dom
    assert "data:image/png;base64," in dom


def test_a_report_on_a_log_without_ground_truth_renders_in_headless_chromium(tmp_path):
    """export -> import (no truth topic) -> a [log] scenario -> run -> report DIR, then the page in Chromium."""
    from filter_zoo.reports.cli import main

    recording, bag, blind = tmp_path / "rec.npz", tmp_path / "robot.bag", tmp_path / "robot.npz"
    assert (
        main(
            [
                "simulate",
                "tracking",
                "--seed",
                "9",
                "--duration",
                "8",
                "--ray-caster",
                "analytic",
                "--out",
                str(recording),
            ]
        )
        == 0
    )
    assert main(["export", str(recording), "--out", str(bag)]) == 0
    assert main(["import", str(bag), "--out", str(blind)]) == 0
    from filter_zoo.world import Recording

    start = ", ".join(f"{value:.6f}" for value in Recording.load(recording).poses[0])
    toml = tmp_path / "robot.toml"
    toml.write_text(f'name = "robot"\n[log]\nfile = "robot.npz"\n[prior]\nkind = "gaussian"\npose = [{start}]\n')
    results, site = tmp_path / "results", tmp_path / "site"
    assert (
        main(["run", str(toml), "--estimators", "ekf,amcl", "--runs", "1", "--workers", "1", "--out", str(results)])
        == 0
    )
    assert main(["report", str(results), "--out", str(site)]) == 0
    result = dump_dom(site / "index.html")
    assert result.returncode == 0, result.stderr
    dom = result.stdout
    assert 'id="without-truth"' in dom and "predictive log-likelihood per scan" in dom
    assert "Left out for want of ground truth: robot" in dom
    assert "data:image/png;base64," in dom  # the trajectories and the disagreement figure are embedded
