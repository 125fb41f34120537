"""Section: the assignment's part (i) claims in full, each decided by a paired test (:mod:`filter_zoo.reports.part_i`)."""

from __future__ import annotations

from filter_zoo.reports.context import ReportContext
from filter_zoo.reports.page import Paragraph, Section

ID = "part-i"
TITLE = "Part (i), measured"
#: The section's opening paragraph.
INTRO = (
    "The assignment's part (i) argues that Kalman filters are cheaper, that truncating the Gaussian avoids "
    "collapse near obstacles, that a particle filter can exploit non-Gaussian noise, and (by the Gaussian "
    "prior) that a uniform prior hurts Kalman filters. Each claim below compares two estimators on the same "
    "recordings: the per-run differences (or log ratios) get a BCa bootstrap interval "
    "(scipy.stats.bootstrap), continuous metrics a Wilcoxon signed-rank test, success flags an exact McNemar "
    "test, and the p-values Holm's correction across the claims. The cost claim is judged at equal accuracy on "
    "the particle filter's cost-accuracy frontier (isotonic fit on log-log axes over its particle counts; the "
    "paired test compares the Kalman filter with the particle count on the conservative side of the crossing). "
    "The truncation claim is judged where truncation acts, and the share of steps it acted on is given for every "
    "scenario."
)


def build(context: ReportContext) -> Section:
    """The section: every part (i) claim with its full sentence."""
    section = Section(ID, TITLE, [Paragraph(INTRO)])
    for finding in context.findings:
        css = {"contradicts": "contradiction"}.get(finding.verdict, "")
        section.paragraphs.append(Paragraph(f"{finding.text} [verdict: {finding.verdict}]", css))
    return section
