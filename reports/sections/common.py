"""Pieces several section modules build on."""

from __future__ import annotations

from collections.abc import Callable

from filter_zoo.reports.context import ReportContext
from filter_zoo.reports.page import Block, Paragraph, Section


def per_scenario(
    context: ReportContext,
    section_id: str,
    title: str,
    intro: str,
    block: Callable[[ReportContext, str], Block | None],
) -> Section:
    """A section opened by ``intro`` with ``block(context, scenario)`` for each scenario (``None``: left out)."""
    blocks = [made for made in (block(context, scenario) for scenario in context.scenarios) if made is not None]
    return Section(section_id, title, [Paragraph(intro)], blocks)


def figure_block(context: ReportContext, figure: object, name: str, caption: str, *paragraphs: Paragraph) -> Block:
    """A block of ``paragraphs`` and one figure, saved as ``name``.png with ``caption``."""
    return Block(paragraphs=list(paragraphs), figures=[context.writer.save(figure, name, caption)])
