"""Pieces several section modules build on."""

from __future__ import annotations

from collections.abc import Callable

from filter_zoo.reports.page import Block, Paragraph, Section
from filter_zoo.reports.report_data import ReportData


def per_scenario(
    context: ReportData,
    section_id: str,
    title: str,
    intro: str,
    block: Callable[[ReportData, str], Block | None],
    needs_truth: bool = False,
) -> Section:
    """A section opened by ``intro`` with ``block(context, scenario)`` for each scenario (``None``: left out).

    A section that ``needs_truth`` leaves out the scenarios recorded without ground truth (logs), and says so.
    """
    scenarios = context.scenarios
    paragraphs = [Paragraph(intro)]
    if needs_truth:
        blind = [scenario for scenario in scenarios if not context.has_truth(scenario)]
        scenarios = [scenario for scenario in scenarios if scenario not in blind]
        if blind:
            paragraphs.append(
                Paragraph(f"Left out for want of ground truth: {', '.join(blind)} (see 'Without ground truth').")
            )
    blocks = [made for made in (block(context, scenario) for scenario in scenarios) if made is not None]
    return Section(section_id, title, paragraphs, blocks)


def figure_block(context: ReportData, figure: object, name: str, caption: str, *paragraphs: Paragraph) -> Block:
    """A block of ``paragraphs`` and one figure, saved as ``name``.png with ``caption``."""
    return Block(paragraphs=list(paragraphs), figures=[context.writer.save(figure, name, caption)])


def bound_standing(context: ReportData, scenario: str) -> tuple[str, str]:
    """``(kind, reasons)`` of the scenario's Cramer-Rao figure: ``"bound"``, ``"reference"`` or ``""`` (none).

    Read from the aggregate table (:func:`~filter_zoo.comparisons.store.tables.aggregate_table`):
    a reference is not a bound, and the page must not call it one.
    """
    rows = context.aggregate.loc[context.aggregate["scenario"] == scenario]
    if not len(rows) or "bound_kind" not in rows:
        return "", ""
    return str(rows["bound_kind"].iloc[0] or ""), str(rows["bound_reasons"].iloc[0] or "")


def bound_name(kind: str) -> str:
    """How a figure's legend names the Cramer-Rao line: a bound, or a reference that is not one here."""
    return "Cramer-Rao bound" if kind == "bound" else "Cramer-Rao reference (not a bound here)"
