"""Section 1, the answer first: per scenario the estimator to trust, then the part (i) claims, reading by reading.

The estimator to trust is chosen by :func:`filter_zoo.comparisons.judging.trust.trusted`
(selected on half the runs, measured on the other half, ties by equivalence,
costs from the timing pass); the claims are the registered readings judged by
:func:`filter_zoo.comparisons.judging.findings.findings`.
"""

from __future__ import annotations

import math

from filter_zoo.comparisons.judging import claims as registry
from filter_zoo.comparisons.judging.consistency import Consistency, consistency
from filter_zoo.comparisons.judging.findings import by_topic
from filter_zoo.comparisons.judging.report_sweep import procedure_text
from filter_zoo.comparisons.judging.trust import RATE_MARGIN, RMSE_RATIO_MARGIN, Trusted, trusted
from filter_zoo.reports.claim_wording import claim_becomes, question, verdict_line
from filter_zoo.reports.formatting import format_number
from filter_zoo.reports.page import Block, Cell, Column, Paragraph, Row, Section, Table
from filter_zoo.reports.report_data import ReportData
from filter_zoo.reports.sections.common import bound_standing

ID = "verdicts"
TITLE = "Verdicts"
#: Place on the page (sections are sorted by it).
ORDER = 10
INTRO = (
    "Per scenario, the estimator to trust: the best by the scenario's primary metric (success rate where the prior "
    "is uniform or the robot is kidnapped, position RMSE otherwise) on the even-numbered runs, its accuracy measured on "
    "the odd-numbered runs (so the pick's luck is not quoted as accuracy), or the cheapest of those equivalent to it "
    f"there (RMSE ratio within {RMSE_RATIO_MARGIN:g}x, success within {RATE_MARGIN * 100:g} points, by an equivalence "
    "test). Step CPU comes from the timing pass (estimators replayed interleaved in one process after a warm-up) "
    "where one ran. Consistency is the estimator's mean NEES over those runs against the 95 % chi-square band of a "
    "consistent filter (overconfident by x: its covariance is about x times too small; see the NEES section); the "
    "ratio is to the Cramer-Rao bound, or to the same recursion as a reference where the bound's regularity "
    "conditions fail (see the summary). Then each of the assignment's part (i) claims, registered before any data, in two readings where "
    "they differ: as the assignment states it (its own filter, pf-seed, against the EKF with truncation) and by best "
    "practice (the package's pf against the same EKF)."
)


def _accuracy(choice: Trusted) -> str:
    if choice.metric == "success":
        return (
            f"localised in {format_number(choice.value * 100)} % [{format_number(choice.low * 100)}, "
            f"{format_number(choice.high * 100)}]"
        )
    interval = f" [{format_number(choice.low)}, {format_number(choice.high)}]" if math.isfinite(choice.low) else ""
    return f"RMSE {format_number(choice.value)} m{interval}"


def _consistency(context: ReportData, scenario: str, choice: Trusted) -> Consistency:
    """The trusted estimator's NEES verdict on the runs its accuracy is measured on."""
    summary = context.summary
    rows = summary[
        (summary["scenario"] == scenario)
        & (summary["estimator"] == choice.label)
        & (summary["status"] == "ok")
        & summary["run"].isin(choice.evaluation_runs)
    ]
    return consistency(rows.get("mean_nees", []))


def _consistency_text(verdict: Consistency) -> str:
    if verdict.word == "unknown":
        return "unknown (no NEES)"
    return f"{verdict.text} (mean NEES {format_number(verdict.mean)}, band [{format_number(verdict.low)}, {format_number(verdict.high)}])"


def _ratio_text(ratio: float, kind: str, basis: str) -> str:
    text = format_number(ratio)
    if math.isfinite(ratio) and kind:
        text += f"x {kind}"
    return text + (" (converged part)" if basis == "converged part" else "")


def trust_table(context: ReportData) -> Table:
    """One row per scenario: the estimator to trust, why, its held-out accuracy, cost and ratio to the bound."""
    columns = [
        "scenario",
        "trust",
        "accuracy (held-out runs)",
        "consistency (held-out runs)",
        "step CPU (ms)",
        "ratio to bound",
        "equivalent to best",
        "runs",
    ]
    rows = []
    for scenario in context.scenarios:
        if not context.has_truth(scenario):
            continue  # no error to rank by: see the section 'Without ground truth'
        basis = str(context.aggregate.loc[context.aggregate["scenario"] == scenario, "ratio_basis"].iloc[0])
        timing = context.design.trust_timing(scenario) if context.design is not None else None
        costs = {label: timing.cost(label)[0] for label in timing.labels} if timing is not None else None
        choice = trusted(context.summary, scenario, basis, costs=costs)
        if choice is None:
            continue
        row = context.aggregate_row(scenario, choice.label)
        ratio = float(row.get("pooled_rmse_to_bound", math.nan)) if row is not None else math.nan
        kind, _ = bound_standing(context, scenario)
        verdict = _consistency(context, scenario, choice)
        reason = "best" if choice.label == choice.best else f"cheapest equivalent to {choice.best}"
        tied = ", ".join(label for label in choice.tied if label != choice.label) or "none"
        source = "" if choice.cost_source == "timing pass" else " (trials)"
        cells = [
            Cell(scenario, None, "text", "scenario"),
            Cell(f"{choice.label} ({reason})", None, "text", "trust"),
            Cell(_accuracy(choice), None, "text", "accuracy"),
            Cell(_consistency_text(verdict), verdict.mean, "text", "consistency"),
            Cell(format_number(choice.cost * 1e3) + source, choice.cost * 1e3, "", "step CPU (ms)"),
            Cell(_ratio_text(ratio, kind, basis), ratio, "", "ratio"),
            Cell(tied, None, "text", "equivalent to best"),
            Cell(
                f"select on {len(choice.selection_runs)}, measure on {len(choice.evaluation_runs)}",
                None,
                "text",
                "runs",
            ),
        ]
        rows.append(Row(cells, scenario))
    text = (
        "scenario",
        "trust",
        "accuracy (held-out runs)",
        "consistency (held-out runs)",
        "equivalent to best",
        "runs",
    )
    return Table("verdict-trust", [Column(title, "text" if title in text else "") for title in columns], rows)


def plain_text(section: Section) -> str:
    """The verdict block as plain text (``OUT/verdicts.txt``, printed by ``filter-zoo report``).

    The trust table, one line per scenario, then the claims, one line per reading.
    """
    lines = ["Estimator to trust"]
    for block in section.blocks:
        for table in block.tables:
            for row in table.rows:
                cells = {cell.column: cell.text for cell in row.cells}
                lines.append(
                    "  "
                    + "  ".join(f"{cells.get(key, '')}" for key in ("scenario", "trust", "accuracy", "step CPU (ms)"))
                    + f" ms CPU  ratio to bound {cells.get('ratio', '')}"
                )
    lines.append("Part (i) claims")
    claims = next((block for block in section.blocks if block.heading == "Part (i) claims"), None)
    for paragraph in claims.paragraphs if claims is not None else []:
        lines.append(("" if paragraph.css == "claim-question" else "    ") + paragraph.text)
    return "\n".join(lines) + "\n"


def build(context: ReportData) -> Section:
    """The verdict block: who to trust per scenario, and the part (i) claims, one line per reading."""
    section = Section(ID, TITLE, [Paragraph(INTRO)])
    trust = Block("Estimator to trust", tables=[trust_table(context)])
    claims = Block("Part (i) claims")
    for topic, found in by_topic(context.findings).items():
        claims.paragraphs.append(Paragraph(f"{question(topic)}:", "claim-question"))
        for finding in found:
            css = {"contradicts": "contradiction"}.get(finding.verdict, "")
            claims.paragraphs.append(Paragraph(verdict_line(finding), css))
        becomes = claim_becomes(topic, found)
        if becomes:
            claims.paragraphs.append(Paragraph(becomes))
    section.blocks = [trust, claims]
    section.paragraphs.append(Paragraph(procedure_text(context.design, context.summary)))
    section.paragraphs.append(
        Paragraph(f"{registry.family_size()} tests; the registration of each is in the section 'Part (i), measured'.")
    )
    return section
