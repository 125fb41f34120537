"""Section: the assignment's part (i) claims, checked against the aggregate table (:mod:`filter_zoo.reports.part_i`)."""

from __future__ import annotations

from filter_zoo.reports import part_i
from filter_zoo.reports.context import ReportContext
from filter_zoo.reports.page import Paragraph, Section

ID = "part-i"
TITLE = "Part (i), measured"
#: The section's opening paragraph.
INTRO = (
    "The assignment's part (i) argues that Kalman filters are cheaper, that truncating the Gaussian avoids "
    "collapse near obstacles, that a particle filter can exploit non-Gaussian noise, and (by the Gaussian "
    "prior) that a uniform prior hurts Kalman filters. Each statement below is generated from this run's "
    "aggregate table."
)


def build(context: ReportContext) -> Section:
    """The section: the part (i) claims, checked (see :mod:`filter_zoo.reports.part_i`)."""
    section = Section(ID, TITLE, [Paragraph(INTRO)])
    for finding in part_i.findings(context.aggregate, context.params):
        css = {"contradicts": "contradiction"}.get(finding.verdict, "")
        section.paragraphs.append(Paragraph(f"{finding.text} [verdict: {finding.verdict}]", css))
    return section
