"""Packaging: one import namespace, ``filter_zoo``, and nothing else at the top level."""

from __future__ import annotations

import shutil
import subprocess
import sys
import venv
from pathlib import Path

import tomllib

import filter_zoo

ROOT = Path(__file__).resolve().parents[1]


def _package_folders() -> set[str]:
    """Every folder below the four top-level packages that holds an ``__init__.py``."""
    names = {"filter_zoo"}
    for top in ("world", "estimators", "comparisons", "reports"):
        for init in (ROOT / top).rglob("__init__.py"):
            relative = init.parent.relative_to(ROOT)
            names.add("filter_zoo." + ".".join(relative.parts))
    return names


def test_every_package_folder_is_listed_in_pyproject():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    assert listed == _package_folders()


def test_the_namespace_maps_onto_the_repository_folders():
    from filter_zoo import comparisons, estimators, reports, world

    for package in (world, estimators, comparisons, reports):
        assert Path(package.__file__).resolve().parent == ROOT / package.__name__.split(".")[1]
    assert filter_zoo.__version__


def test_the_wheel_adds_only_filter_zoo_to_site_packages(tmp_path):
    """Build a real (non-editable) wheel, install it into a fresh venv, diff site-packages."""
    # Build from a copy: setuptools leaves build/ and *.egg-info/ in the source folder.
    source = tmp_path / "source"
    shutil.copytree(
        ROOT,
        source,
        ignore=shutil.ignore_patterns(".git", "build", "*.egg-info", "__pycache__", "filter-zoo-report", "results"),
    )
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir", str(wheels), str(source)],
        check=True,
    )
    (wheel,) = wheels.glob("filter_zoo-*.whl")
    environment = tmp_path / "venv"
    venv.create(environment, with_pip=True)
    python = environment / "bin" / "python"
    site = Path(
        subprocess.run(
            [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    )
    before = {entry.name for entry in site.iterdir()}
    subprocess.run([python, "-m", "pip", "install", "--quiet", "--no-deps", str(wheel)], check=True)
    added = {entry.name for entry in site.iterdir()} - before
    assert {name for name in added if not name.endswith(".dist-info")} == {"filter_zoo"}
    installed = site / "filter_zoo"
    for package in _package_folders():
        assert (installed.joinpath(*package.split(".")[1:]) / "__init__.py").is_file(), package
    assert (installed / "reports" / "templates" / "report.html.j2").is_file()
    assert list((installed / "comparisons" / "scenarios" / "examples").glob("*.toml"))


def test_the_development_guide_shows_every_package_folder_in_its_tree():
    """The layout in docs/guide/development.md is the tree: each package folder at its depth, nothing else."""
    text = (ROOT / "docs" / "guide" / "development.md").read_text()
    block = text.split("```text", 1)[1].split("```", 1)[0]
    shown, parents = set(), []
    for line in block.splitlines():
        name = line.strip().split(" ", 1)[0]
        if not name.endswith("/"):
            continue  # a description's continuation line
        depth = (len(line) - len(line.lstrip())) // 2
        parents = [*parents[:depth], name.rstrip("/")]
        shown.add(".".join(parents))
    # The shipped examples folder holds data, not modules.
    assert shown == _package_folders() - {"filter_zoo.comparisons.scenarios.examples"}
