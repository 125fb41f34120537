"""A quick report builds from a real (small) sweep, and its content matches the store."""

from __future__ import annotations

import base64
import html
import io
import math
import re
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from filter_zoo.comparisons.exercises import exercise_settings, run_exercises
from filter_zoo.comparisons.judging import claims as registry
from filter_zoo.comparisons.scenarios import get_scenario
from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.comparisons.sweeps.runner import run_sweep
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.reports.cli import main
from filter_zoo.reports.sections import section_titles
from filter_zoo.reports.sections.summary import SUMMARY_COLUMNS

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SCENARIOS = ("tracking", "global", "heavy-tailed")
ESTIMATORS = ("pf-seed", "pf:particle_count=100", "pf:particle_count=300", "ekf", "ekf:truncate=False")
ROOT_SEED = 11


class _Page(HTMLParser):
    """Collects ids, images, table cells and paragraphs of the report."""

    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()
        self.images: list[str] = []
        self.cells: list[dict] = []
        self.paragraphs: list[str] = []
        self._table: str | None = None
        self._row: str | None = None
        self._cell: dict | None = None
        self._paragraph: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        if "id" in attributes:
            self.ids.add(attributes["id"])
        if tag == "img":
            self.images.append(attributes["src"])
        elif tag == "table":
            self._table = attributes.get("data-table")
        elif tag == "tr":
            self._row = attributes.get("data-key")
        elif tag == "td":
            self._cell = {
                "table": self._table,
                "row": self._row,
                "css": attributes.get("class", ""),
                "column": attributes.get("data-column"),
                "value": attributes.get("data-value"),
                "text": "",
            }
        elif tag == "p":
            self._paragraph = []

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self.cells.append(self._cell)
            self._cell = None
        elif tag == "p" and self._paragraph is not None:
            self.paragraphs.append("".join(self._paragraph))
            self._paragraph = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell["text"] += data
        if self._paragraph is not None:
            self._paragraph.append(data)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A 2-run sweep of 5 s scenarios and the quick exercises, then `filter-zoo report DIR --quick` on it."""
    root = tmp_path_factory.mktemp("report")
    results = root / "results"
    scenarios = [get_scenario(name).with_duration(5.0) for name in SCENARIOS]
    run_sweep(
        scenarios,
        [EstimatorConfig.parse(spec) for spec in ESTIMATORS],
        2,
        ROOT_SEED,
        results,
        workers=1,
        progress=False,
    )
    run_exercises(results, exercise_settings(quick=True))
    before = {path: path.stat().st_mtime_ns for path in results.rglob("*.npz")}
    out = root / "site"
    assert main(["report", str(results), "--out", str(out), "--quick"]) == 0
    after = {path: path.stat().st_mtime_ns for path in results.rglob("*.npz")}
    assert after == before, "building from DIR must not re-run or rewrite any trial"
    page = (out / "index.html").read_text(encoding="utf-8")
    parser = _Page()
    parser.feed(page)
    return {"store": ResultsStore(results), "results": results, "out": out, "page": page, "parsed": parser}


def test_every_section_is_present(built):
    ids = built["parsed"].ids
    # Every scenario here has ground truth: the truth-free section is left out, and the numbers close up.
    present = {key: title for key, title in section_titles().items() if key != "without-truth"}
    for section in present:
        assert section in ids
    assert "without-truth" not in ids
    assert "reproducibility" in ids
    assert "animation" in ids
    for number, title in enumerate(present.values(), start=1):
        assert f"<h2>{number}. {title}</h2>" in html.unescape(built["page"])


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def test_summary_numbers_equal_the_store_aggregates(built):
    aggregate = built["store"].aggregate()
    cells = [cell for cell in built["parsed"].cells if (cell["table"] or "").startswith("summary-")]
    checked = 0
    for cell in cells:
        if cell["column"] not in SUMMARY_COLUMNS:
            continue
        scenario = cell["table"][len("summary-") :]
        column = SUMMARY_COLUMNS[cell["column"]][0]
        row = aggregate[(aggregate["scenario"] == scenario) & (aggregate["estimator"] == cell["row"])]
        assert len(row) == 1
        assert _same(float(cell["value"]), float(row.iloc[0][column])), (scenario, cell["row"], column)
        checked += 1
    # Every scenario x estimator x summary column appears once.
    assert checked == len(SCENARIOS) * len(ESTIMATORS) * len(SUMMARY_COLUMNS)


def test_best_values_are_highlighted(built):
    aggregate = built["store"].aggregate()
    cells = [cell for cell in built["parsed"].cells if cell["table"] == "summary-tracking"]
    rmse = [cell for cell in cells if cell["column"] == "position RMSE (m)"]
    best = [cell["row"] for cell in rmse if "best" in cell["css"]]
    rows = aggregate[aggregate["scenario"] == "tracking"]
    assert best == list(rows.loc[rows["position_rmse"] == rows["position_rmse"].min(), "estimator"])
    success = [cell for cell in cells if cell["column"] == "success rate (%)"]
    top = rows["success_rate"].max()
    assert {cell["row"] for cell in success if "best" in cell["css"]} == set(
        rows.loc[rows["success_rate"] == top, "estimator"]
    )


def test_figures_are_valid_pngs_and_embedded(built):
    out = built["out"]
    files = sorted(out.glob("*.png"))
    names = {path.stem for path in files}
    for prefix in ("accuracy-cost-", "error-over-time-", "trajectory-", "nees-"):
        assert {prefix + name for name in SCENARIOS} <= names
    for expected in (
        "exercise1-euler",
        "exercise1-rk4",
        "exercise1-loop-euler",
        "exercise1-loop-rk4",
        "exercise1-adaptive-euler",
        "exercise1-adaptive-rk4",
        "exercise2-braitenberg-path",
        "exercise2-rule-based-path",
        "exercise2-robustness",
        "exercise3-trajectory",
        "exercise3-error",
        "exercise3-convergence",
    ):
        assert expected in names
    embedded = {
        base64.b64decode(src.split(",", 1)[1]) for src in built["parsed"].images if src.startswith("data:image/png")
    }
    for path in files:
        data = path.read_bytes()
        assert len(data) > 1000 and data[:8] == PNG_MAGIC
        with Image.open(path) as image:
            image.verify()
        assert data in embedded, f"{path.name} is not embedded in the page"
    # Self-contained: no external resources.
    assert not re.search(r'(src|href)="(https?:)?//', built["page"])


def test_animation_is_a_multi_frame_gif(built):
    (gif,) = built["out"].glob("*.gif")
    data = gif.read_bytes()
    assert data[:6] in (b"GIF87a", b"GIF89a")
    with Image.open(io.BytesIO(data)) as image:
        assert image.n_frames > 5
    assert f"data:image/gif;base64,{base64.b64encode(data).decode()}" in built["page"]


def test_verdict_block_opens_the_page_and_quotes_every_registered_reading(built):
    from filter_zoo.comparisons.judging.findings import findings
    from filter_zoo.reports.claim_wording import registration, verdict_line

    page, paragraphs = built["page"], built["parsed"].paragraphs
    assert page.index('id="verdicts"') < page.index('id="summary"')
    found = findings(built["store"].summary())
    assert [f.key for f in found] == [reading.key for reading in registry.readings()]
    for finding in found:
        assert finding.verdict in ("agrees", "contradicts", "undecided", "not tested")
        assert any(verdict_line(finding) in paragraph for paragraph in paragraphs), verdict_line(finding)
    # The registrations are on the page, reading by reading.
    cells = [cell for cell in built["parsed"].cells if cell["table"] == "claim-registrations"]
    assert {cell["row"] for cell in cells} == {finding.key for finding in found}
    assert {registration(finding) for finding in found} <= {cell["text"] for cell in cells}
    # The estimator to trust, per scenario.
    trust_rows = [cell for cell in built["parsed"].cells if cell["table"] == "verdict-trust"]
    assert {cell["row"] for cell in trust_rows} == set(SCENARIOS)


def test_consistency_is_a_verdict_beside_accuracy_and_the_bound_says_what_it_is(built):
    from filter_zoo.comparisons.judging.consistency import consistency

    summary, aggregate = built["store"].summary(), built["store"].aggregate()
    words = ("consistent", "overconfident by", "underconfident by", "unknown")
    trust = {cell["row"]: cell for cell in built["parsed"].cells if cell["table"] == "verdict-trust"}
    for scenario in SCENARIOS:
        cells = [cell for cell in built["parsed"].cells if cell["table"] == "verdict-trust" and cell["row"] == scenario]
        consistency_cell = next(cell for cell in cells if cell["column"] == "consistency")
        assert consistency_cell["text"].startswith(words), consistency_cell["text"]
        # Every estimator's mean NEES in the summary carries the verdict on all its runs.
        for cell in built["parsed"].cells:
            if cell["table"] == f"summary-{scenario}" and cell["column"] == "mean NEES":
                rows = summary[(summary["scenario"] == scenario) & (summary["estimator"] == cell["row"])]
                assert f"({consistency(rows['mean_nees']).text})" in cell["text"], cell["text"]
        # The built-in arena's cylinder makes every bound here a reference; the page never calls it a bound.
        kind = aggregate.loc[aggregate["scenario"] == scenario, "bound_kind"].iloc[0]
        assert kind == "reference"
        ratios = [
            c for c in built["parsed"].cells if c["table"] == f"summary-{scenario}" and c["column"] == "ratio to bound"
        ]
        assert all("(reference)" in c["text"] for c in ratios if c["text"] != "n/a")
        assert any("(reference)" in c["text"] for c in ratios), ratios
        ratio_cell = next(cell for cell in cells if cell["column"] == "ratio")
        assert "bound" not in ratio_cell["text"], ratio_cell["text"]
    assert trust and any("Whole-run Cramer-Rao reference" in paragraph for paragraph in built["parsed"].paragraphs)


def test_the_sweep_stores_each_estimators_tags(built):
    from filter_zoo.estimators import get_tags

    store = built["store"]
    for entry in store.config()["estimators"].values():
        assert entry["tags"]["family"] == get_tags(entry["name"]).family
    summary = store.summary()
    for label, family in summary.groupby("estimator")["estimator_family"].first().items():
        assert family == get_tags(label.split("[")[0]).family


def test_parameter_column_shows_non_defaults_and_folds_the_rest(built):
    cells = [c for c in built["parsed"].cells if c["table"] == "summary-tracking" and c["column"] == "parameters"]
    by_row = {cell["row"]: cell["text"] for cell in cells}
    assert by_row["ekf"].startswith("defaults")
    assert by_row["ekf[truncate=False]"].startswith("truncate=False")
    assert "<details><summary>all parameters</summary>ekf(gate_probability=" in built["page"]


def test_trials_csv_is_the_store_summary(built):
    exported = pd.read_csv(built["out"] / "trials.csv")
    summary = built["store"].summary()
    assert len(exported) == len(summary) == len(SCENARIOS) * len(ESTIMATORS) * 2
    assert np.allclose(exported["position_rmse"], summary["position_rmse"])


def test_footer_reproduces_the_run(built):
    page = built["page"]
    assert f'data-root-seed="{ROOT_SEED}"' in page
    for package in ("numpy", "scipy", "filterpy", "pybullet", "matplotlib"):
        assert f'<th class="text">{package}</th>' in page
    assert "filter-zoo report" in page and "--quick" in page
    assert "CPU" in page


def test_report_errors_are_one_line(tmp_path, capsys):
    assert main(["report", str(tmp_path / "missing")]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "does not exist" in error
    assert main(["report", str(tmp_path), "--runs", "3"]) == 2
    assert "cannot be used with DIR" in capsys.readouterr().err
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "not a results directory" in capsys.readouterr().err


def test_nees_band_covers_a_consistent_filter_at_its_confidence():
    from scipy import stats

    from filter_zoo.estimators.statistics import nees_band

    # Consistent 3-dof errors: each run's NEES is chi-square(3); average 6 runs at 4000 steps.
    rng = np.random.default_rng(5)
    runs, steps = 6, 4000
    average = rng.chisquare(3, size=(runs, steps)).mean(axis=0)
    low, high = nees_band(runs)
    inside = int(np.count_nonzero((average >= low) & (average <= high)))
    # The count inside is Binomial(steps, 0.95); accept its central 99.9 % range.
    lower, upper = stats.binom.ppf([0.0005, 0.9995], steps, 0.95)
    assert lower <= inside <= upper


def test_sweep_plan_defaults_and_overrides():
    from filter_zoo.comparisons.sweeps import plan as cli

    plan = cli.sweep_plan(None, None, None, quick=False)
    passes = plan.passes
    (main_scenarios, main_estimators), multimodal, (frontier_scenarios, frontier_estimators), twin, world, real = passes
    # The grid and the Gaussian sum where multimodality matters: the uniform prior and the kidnap.
    assert multimodal == (("global", "kidnapped"), "grid,gsf")
    assert {"rpf", "iekf", "inekf"} <= set(main_estimators.split(","))
    assert twin == ((cli.TWIN_SCENARIO,), ",".join(cli.TWIN_ESTIMATORS))
    assert main_scenarios == cli.DEFAULT_SCENARIOS and plan.runs == cli.DEFAULT_RUNS and plan.duration is None
    assert "ekf" in main_estimators.split(",") and "ekf:truncate=False" in main_estimators.split(",")
    assert frontier_scenarios == (cli.FRONTIER_SCENARIO,)
    assert frontier_estimators == ",".join(f"pf:particle_count={n}" for n in cli.FRONTIER_COUNTS)
    assert world == ((cli.WORLD_SCENARIO,), ",".join(cli.WORLD_ESTIMATORS))  # a user's kind of map
    assert real == (("aces",), "amcl,pf,ekf,ukf")  # the shipped real-data log
    quick = cli.sweep_plan(None, None, None, quick=True)
    assert all(cli.WORLD_SCENARIO not in scenarios for scenarios, _ in quick.passes)
    assert all("aces" not in scenarios for scenarios, _ in quick.passes)
    assert quick.runs == cli.QUICK_RUNS and quick.duration == cli.QUICK_DURATION
    # Explicit estimators run exactly as given, and a scenario list without the frontier scenario has no frontier.
    chosen = cli.sweep_plan("global,tracking", "ekf", 3, quick=False)
    assert chosen.passes == [(("global", "tracking"), "ekf")] and chosen.runs == 3
    assert cli.sweep_plan("global", None, None, quick=False).passes[1:] == [(("global",), "grid,gsf")]
    assert len(cli.sweep_plan("tracking", None, None, quick=False).passes) == 2  # the frontier only
    with pytest.raises(ValueError, match="empty"):
        cli.sweep_plan("global,,tracking", None, None, quick=False)


def _raise(*args, **kwargs):
    raise AssertionError("the report must not simulate")


class _NoScene:
    def __init__(self, *args, **kwargs):
        _raise()


def _without_timestamp(page: str) -> str:
    return re.sub(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC", "", page)


def test_report_from_dir_rerenders_from_stored_results_alone(built, tmp_path, monkeypatch):
    import filter_zoo.comparisons.scenarios.model as scenarios
    import filter_zoo.world as world
    import filter_zoo.world.scenes.bullet as scene
    import filter_zoo.world.simulation as simulation

    for module, name in ((simulation, "simulate"), (world, "simulate"), (scenarios, "simulate_world")):
        monkeypatch.setattr(module, name, _raise)
    monkeypatch.setattr(scene, "Scene", _NoScene)
    out = tmp_path / "again"
    assert main(["report", str(built["results"]), "--out", str(out), "--quick"]) == 0
    page = (out / "index.html").read_text(encoding="utf-8")
    # Deterministic: the same page (but for when it was generated) and the same figures, byte for byte.
    assert _without_timestamp(page) == _without_timestamp(built["page"]).replace(str(built["out"]), str(out))
    for path in sorted(built["out"].glob("*.png")):
        assert (out / path.name).read_bytes() == path.read_bytes(), path.name


def test_report_without_stored_exercises_says_so(built, tmp_path):
    import shutil

    results = tmp_path / "results"
    shutil.copytree(built["results"], results, ignore=shutil.ignore_patterns("exercises"))
    out = tmp_path / "site"
    assert main(["report", str(results), "--out", str(out)]) == 0
    parsed = _Page()
    parsed.feed((out / "index.html").read_text(encoding="utf-8"))
    assert any("no stored runs of the assignment's exercises" in paragraph for paragraph in parsed.paragraphs)
    # Exercise 3 is a stored exercise too (the assignment's own set-up), not the sweep's pf-seed trials.
    assert not list(out.glob("exercise*.png"))


def test_the_cost_split_is_stored_and_shown(tmp_path):
    """The Gaussian filters' step split is measured once into DIR and read back by the report (no re-measuring)."""
    from filter_zoo.comparisons.measures.cost_split import load_cost_split, measure_cost_split
    from filter_zoo.reports.sections.claims import cost_split_block

    class _Context:
        class store:  # noqa: N801 - stands in for the context's store
            path = tmp_path

    assert "Not measured" in cost_split_block(_Context()).paragraphs[0].text
    measure_cost_split(tmp_path, quick=True)
    stored = load_cost_split(tmp_path)
    assert [row["filter"] for row in stored["rows"]] == ["ekf", "ukf", "ckf", "enkf"]
    for row in stored["rows"]:
        parts = [row[f"{part}_cpu_us"] for part in ("filterpy", "process_noise", "measurement")]
        assert all(value > 0 for value in parts) and 0 < row["safety_share_cpu"] < 1
    block = cost_split_block(_Context())
    assert block.tables and len(block.tables[0].rows) == 4
