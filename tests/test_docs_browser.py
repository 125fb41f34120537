"""The built documentation opens in headless Chromium and leads to the user guide, the API and the gallery.

Runs where the site is built (``sphinx-build -W docs docs/_build``, which ``.ci/run`` does before pytest);
skipped elsewhere, and failed in CI if the site or Chromium is missing.
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import pytest
from headless_chromium import IN_CI, dump_dom, require_chromium

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "docs" / "_build"
GUIDE_PAGES = ("scenarios", "estimators", "kit", "sweeps", "report", "real-data", "performance", "development")


@pytest.fixture(autouse=True)
def _site_and_browser() -> None:
    if not (SITE / "index.html").exists():
        message = "the documentation is not built (pip install -e '.[docs]' && sphinx-build -W docs docs/_build)"
        if IN_CI:
            pytest.fail(f"{message}; .ci/run builds it before pytest")
        pytest.skip(message)
    require_chromium("the built pages are still checked by sphinx-build -W")


def _dom(page: str) -> str:
    result = dump_dom(SITE / page)
    assert result.returncode == 0, result.stderr
    return result.stdout


def _links(dom: str) -> set[str]:
    return {href.split("#")[0] for href in re.findall(r'href="([^"]+)"', dom)}


def test_the_index_leads_to_the_user_guide_the_api_and_the_gallery():
    dom = _dom("index.html")
    links = _links(dom)
    assert {"guide/index.html", "api.html", "auto_examples/index.html", "changelog.html"} <= links
    assert "User guide" in dom and "API reference" in dom


def test_the_user_guide_lists_its_pages_and_they_open():
    links = _links(_dom("guide/index.html"))
    assert {f"{page}.html" for page in GUIDE_PAGES} <= links
    estimators = _dom("guide/estimators.html")
    assert "Plugging in your own estimator" in estimators and "kit.html" in estimators


def test_the_api_reference_has_a_page_per_package_with_its_modules():
    links = _links(_dom("api.html"))
    packages = ("world", "estimators", "comparisons", "reports")
    assert {f"generated/filter_zoo.{package}.html" for package in packages} <= links
    registry = _dom("generated/filter_zoo.estimators.registry.html")
    assert 'id="filter_zoo.estimators.registry.make"' in registry  # autodoc rendered the function's docstring


def test_the_kit_page_lists_every_registered_check():
    from filter_zoo.estimators.checks.runner import all_checks

    dom = _dom("guide/kit.html")
    missing = [check.__name__ for check in all_checks() if check.__name__ not in dom]
    assert missing == []


def test_the_performance_page_shows_every_committed_bench_file():
    benches = sorted((ROOT / "docs" / "bench").glob("*.json"))
    assert len(benches) >= 2  # the full bench and the store_scale / dask_sweep run
    # As a reader sees it: entities decoded, and Sphinx's typographic apostrophe read as the file's.
    dom = html.unescape(_dom("guide/performance.html")).replace("\u2019", "'")
    for bench in benches:
        data = json.loads(bench.read_text(encoding="utf-8"))
        assert bench.name in dom and data["machine"]["cpu"] in dom
        missing = [target["target"] for target in data["targets"] if target["target"] not in dom]
        assert missing == [], bench.name


def test_the_gallery_examples_ran_and_show_their_figures():
    dom = _dom("auto_examples/plot_compare_estimators.html")
    assert re.search(r'<img[^>]+src="../_images/sphx_glr_plot_compare_estimators_001\.png"', dom)
    assert (SITE / "_images" / "sphx_glr_plot_compare_estimators_001.png").stat().st_size > 1000
