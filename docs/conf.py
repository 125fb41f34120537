"""Sphinx configuration of the filter-zoo documentation (``sphinx-build -W docs docs/_build``)."""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

# The gallery renders figures to files; no display is needed (or wanted in CI).
matplotlib.use("Agg")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import offline_inventories  # noqa: E402  (from _ext, on the path above)

import filter_zoo  # noqa: E402  (after the path and backend are set)

project = "filter-zoo"
author = "filter-zoo contributors"
copyright = "filter-zoo contributors"
release = filter_zoo.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "fz_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "examples/README.rst", "bench/*.md"]
templates_path = ["_templates"]

# Command lines and names are quoted as typed: no curly quotes, no "--" turned into a dash.
smartquotes = False

html_theme = "furo"
html_title = f"filter-zoo {release}"
html_static_path: list[str] = []

# API reference: one page per module, generated from the docstrings.
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "none"  # numpydoc's Parameters sections already state the types
autodoc_member_order = "bysource"
# Methods that only override a library's (filterpy's predict, concurrent.futures' submit) keep their own
# docstrings, not the library's, whose markup is not numpydoc.
autodoc_inherit_docstrings = False
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]

# numpy, scipy, filterpy, pandas and Python: their published inventories first, and where those cannot be
# downloaded (an offline machine) a small local one naming the objects these docs link to.
intersphinx_mapping = offline_inventories.write(HERE / "_build" / ".inventories")
intersphinx_timeout = 10

sphinx_gallery_conf = {
    "examples_dirs": ["examples"],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "reset_modules": ("matplotlib",),
}
