"""The report's page model: sections of paragraphs, tables, figures and an animation, and the footer.

Plain data, filled in by the section modules (:mod:`filter_zoo.reports.sections`)
and turned into HTML by :mod:`filter_zoo.reports.render`. Numbers in tables
carry their unrounded value (:attr:`Cell.value`), rendered as a
``data-value`` attribute so tests (and anyone scraping the page) can compare
them with the store.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from filter_zoo.reports.figures import SavedFigure


@dataclass
class Paragraph:
    """One paragraph of text (plain text; the template escapes it)."""

    text: str
    css: str = ""


@dataclass
class Cell:
    """A table cell: displayed ``text``, unrounded ``value`` (numbers only), CSS class, column key, details."""

    text: str
    value: float | None = None
    css: str = ""
    column: str = ""
    #: Shown in a collapsible ``<details>`` element after the text ("" for none).
    details: str = ""
    #: Anchor id elsewhere on the page the cell's text links to ("" for none).
    link: str = ""


@dataclass
class Column:
    """A table header."""

    title: str
    css: str = ""


@dataclass
class Row:
    """A table row; ``key`` identifies it (e.g. the estimator label)."""

    cells: list[Cell]
    key: str = ""


@dataclass
class Table:
    """A rendered table; ``name`` becomes ``data-table`` so it can be found in the page."""

    name: str
    columns: list[Column]
    rows: list[Row]
    css_class: str = ""


@dataclass
class Animation:
    """The embedded GIF."""

    data_uri: str
    caption: str
    file: str


@dataclass
class Block:
    """A sub-section: optional heading, paragraphs, tables, figures, an animation."""

    heading: str = ""
    paragraphs: list[Paragraph] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    figures: list[SavedFigure] = field(default_factory=list)
    animation: Animation | None = None


@dataclass
class Section:
    """A numbered section of the page."""

    id: str
    title: str
    paragraphs: list[Paragraph] = field(default_factory=list)
    blocks: list[Block] = field(default_factory=list)
    #: Its place in :func:`filter_zoo.reports.sections.sections` (set when the page is built; 0: unnumbered).
    number: int = 0


@dataclass
class Footer:
    """The last section: what is needed to reproduce the page."""

    command: str
    root_seed: Any
    generated: str
    cpu: str
    platform: str
    versions: list[tuple[str, str]]
    files: list[str]
    threads: list[tuple[str, str]] = field(default_factory=list)
    number: int = 0
